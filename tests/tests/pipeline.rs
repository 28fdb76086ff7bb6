//! The three transports between producer and consumer carry the same
//! recording: crack records must be bit-identical whichever way the frames
//! travel, and a live pipe is processed while the producer still runs.

use std::io::{BufReader, Write};
use std::process::{Command, Stdio};

use protocol::transport::channel::channel;
use protocol::transport::mcap::{McapSink, McapSource};
use protocol::{Message, MessageSink, MessageSource};
use tests::bins::{binary, scratch_dir, workspace_root};
use tests::recording::{bond_breaks, read_all, summary};

/// Small but non-trivial: the paper's 5×5×10 network, dried nonviscously,
/// with a force scale at which some but not all bonds break.
const SCENE_SETS: &[&str] = &["--set", "forces.scale_n=1e-7"];

fn material() -> String {
    workspace_root()
        .join("materials/stiff-alumina.toml")
        .display()
        .to_string()
}

fn producer() -> Command {
    let mut c = Command::new(binary("pnm-producer"));
    c.args(SCENE_SETS).arg("--quiet");
    c
}

fn consumer() -> Command {
    let mut c = Command::new(binary("dem-consumer"));
    c.args(["--material", &material(), "--quiet", "--threads", "1"]);
    c
}

#[test]
fn pipe_file_and_channel_give_identical_cracks() {
    let dir = scratch_dir("transports");

    // 1. Through an MCAP file.
    let rec = dir.join("drying.mcap");
    let st = producer().arg("--out").arg(&rec).status().unwrap();
    assert!(st.success(), "producer failed: {st}");
    let via_file = dir.join("via-file.mcap");
    let st = consumer()
        .arg("--input")
        .arg(&rec)
        .arg("--out")
        .arg(&via_file)
        .status()
        .unwrap();
    assert!(st.success(), "consumer on file failed: {st}");

    // 2. Through an OS pipe between the two processes.
    let via_pipe = dir.join("via-pipe.mcap");
    let mut prod = producer()
        .args(["--out", "-"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let st = consumer()
        .args(["--input", "-"])
        .arg("--out")
        .arg(&via_pipe)
        .stdin(prod.stdout.take().unwrap())
        .status()
        .unwrap();
    assert!(st.success(), "consumer on pipe failed: {st}");
    assert!(prod.wait().unwrap().success());

    // 3. Through the in-process channel, both sides in this process.
    let scene = pnm_producer::Scene::load(None, &["forces.scale_n=1e-7".to_string()]).unwrap();
    let (mut tx, mut rx) = channel(8);
    let drying = std::thread::spawn(move || {
        pnm_producer::run(&scene, &mut tx, &mut pnm_producer::Silent).unwrap()
    });
    let mat =
        dem_consumer::material::MaterialSource::read(std::path::Path::new(&material())).unwrap();
    let via_channel = dir.join("via-channel.mcap");
    let mut sink = McapSink::create_file(&via_channel).unwrap();
    let items = dem_consumer::replay::source_items(&mut rx);
    let s = dem_consumer::replay::replay(items, &mat, &mut sink, 1);
    drop(sink);
    drying.join().unwrap();
    assert_eq!(s.status, protocol::RunStatus::Complete);

    let file = read_all(&via_file);
    let pipe = read_all(&via_pipe);
    let chan = read_all(&via_channel);
    let cracks = bond_breaks(&file);
    let total = summary(&file).expect("summary").bonds_total;
    assert!(
        !cracks.is_empty() && (cracks.len() as u64) < total,
        "the scene should break some but not all bonds, broke {} of {total}",
        cracks.len()
    );
    // Bit-identical: compare the encoded bytes, not just float equality.
    let bytes = |v: &Vec<protocol::BondBreak>| serde_json_bytes(v);
    assert_eq!(bytes(&cracks), bytes(&bond_breaks(&pipe)), "file vs pipe");
    assert_eq!(
        bytes(&cracks),
        bytes(&bond_breaks(&chan)),
        "file vs channel"
    );
}

fn serde_json_bytes(v: &[protocol::BondBreak]) -> Vec<Vec<u8>> {
    v.iter()
        .map(|b| protocol::codec::encode(&Message::BondBreak(b.clone())).unwrap())
        .collect()
}

#[test]
fn consumer_processes_a_live_stream_before_it_ends() {
    // This test is the producer: it writes the producer's own recording into
    // the consumer's stdin one frame at a time and waits for the consumer's
    // equilibrium report of that frame on the consumer's stdout before it
    // sends the next one. A consumer that waited for end of input would hang
    // here (the test then fails on the read timeout of the harness).
    let dir = scratch_dir("live");
    let rec = dir.join("drying.mcap");
    let st = producer().arg("--out").arg(&rec).status().unwrap();
    assert!(st.success());
    let msgs = read_all(&rec);

    let mut cons = consumer()
        .args(["--input", "-", "--out", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdin = cons.stdin.take().unwrap();
    let mut sink = McapSink::stream(Box::new(stdin), "<consumer stdin>").unwrap();
    let mut out = McapSource::from_reader(
        Box::new(BufReader::new(cons.stdout.take().unwrap())),
        "<consumer stdout>",
    );
    let mut frames_checked = 0;
    for m in &msgs {
        sink.write(m).unwrap();
        if let Message::Forces(f) = m {
            // Read the consumer's output until this frame's report appears.
            loop {
                match out.next_message() {
                    Some(Ok(Message::Equilibrium(e))) if e.frame_seq == f.seq => break,
                    Some(Ok(_)) => {}
                    other => panic!("consumer output ended before frame {}: {other:?}", f.seq),
                }
            }
            frames_checked += 1;
            if frames_checked == 5 {
                break;
            }
        }
    }
    assert_eq!(frames_checked, 5);
    sink.finish().unwrap();
    drop(sink);
    // Drain the rest so the consumer can finish and exit.
    while let Some(Ok(_)) = out.next_message() {}
    let _ = cons.wait();
}

#[test]
fn producer_writes_a_readable_default_recording() {
    let dir = scratch_dir("default");
    let rec = dir.join("d.mcap");
    let st = Command::new(binary("pnm-producer"))
        .args(["--quiet", "--out"])
        .arg(&rec)
        .status()
        .unwrap();
    assert!(st.success());
    let msgs = read_all(&rec);
    assert!(matches!(msgs.first(), Some(Message::Header(_))));
    assert!(matches!(msgs.last(), Some(Message::DryingEnd(_))));
    let _ = std::io::stdout().flush();
}
