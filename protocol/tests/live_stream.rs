//! A reader at the far end of an OS pipe gets each message as soon as it is
//! written, not at end of stream.

mod common;

use std::sync::mpsc;
use std::time::Duration;

use common::*;
use protocol::transport::{McapSink, McapSource};
use protocol::*;

const PATIENCE: Duration = Duration::from_secs(20);

#[test]
fn reader_receives_message_one_before_message_two_is_written() {
    let msgs = recording(3, 100);
    let (r, w) = std::io::pipe().unwrap();
    let (ack_tx, ack_rx) = mpsc::channel::<()>();
    let (got_tx, got_rx) = mpsc::channel::<Result<Message, String>>();

    let to_write = msgs.clone();
    let writer = std::thread::spawn(move || {
        // Buffered like stdout: the per-message flush must push it through.
        let out = std::io::BufWriter::with_capacity(1 << 20, w);
        let mut sink = McapSink::stream(Box::new(out), "<pipe>").unwrap();
        for (i, m) in to_write.iter().enumerate() {
            sink.write(m).unwrap();
            // Hold message i+1 back until the reader has message i.
            if ack_rx.recv_timeout(PATIENCE).is_err() {
                return Err(format!("reader never acknowledged message {i}"));
            }
        }
        sink.finish().map_err(|e| e.to_string())
    });
    let reader = std::thread::spawn(move || {
        let mut source = McapSource::from_reader(Box::new(std::io::BufReader::new(r)), "<pipe>");
        while let Some(m) = source.next_message() {
            if got_tx.send(m.map_err(|e| e.to_string())).is_err() {
                break;
            }
        }
    });

    for (i, expected) in msgs.iter().enumerate() {
        let got = got_rx
            .recv_timeout(PATIENCE)
            .unwrap_or_else(|_| panic!("message {i} did not arrive while the writer waited"));
        assert_eq!(&got.unwrap(), expected, "message {i}");
        ack_tx.send(()).unwrap();
    }
    writer.join().unwrap().unwrap();
    reader.join().unwrap();
    assert!(got_rx.try_recv().is_err(), "nothing after the last message");
}
