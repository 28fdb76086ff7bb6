//! `protocol::output`, the one place every output file of the three
//! binaries is created: written under a temporary name, renamed into place
//! when complete, and refused when it is one of the inputs (at the library
//! level; the binaries' own tests run the command lines).

mod common;
#[path = "support/exits.rs"]
mod exits;

use std::path::{Path, PathBuf};

use common::*;
use exits::partials;
use protocol::output::{End, PendingFile, partial_path, refuse_inputs_as_outputs, write_file};
use protocol::transport::{McapSink, McapSource};
use protocol::*;

fn dir(name: &str) -> PathBuf {
    let d = temp_path(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The target keeps its old content until the new one is complete,
/// and a pending file that is neither committed nor kept leaves nothing.
#[test]
fn target_changes_only_on_commit() {
    let d = dir("commit");
    let target = d.join("out.bin");
    std::fs::write(&target, b"old").unwrap();
    let (pending, mut file) = PendingFile::create(&target).unwrap();
    assert_eq!(pending.writing_to(), partial_path(&target).unwrap());
    std::io::Write::write_all(&mut file, b"new content").unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"old");
    pending.commit().unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"new content");
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));

    let (pending, mut file) = PendingFile::create(&target).unwrap();
    std::io::Write::write_all(&mut file, b"abandoned").unwrap();
    drop(pending);
    assert_eq!(std::fs::read(&target).unwrap(), b"new content");
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));

    // Kept (after a failed write): the target is untouched, the bytes stay.
    let (pending, mut file) = PendingFile::create(&target).unwrap();
    std::io::Write::write_all(&mut file, b"half").unwrap();
    let kept = pending.keep().expect("a regular file has a temporary");
    assert_eq!(std::fs::read(&kept).unwrap(), b"half");
    assert_eq!(std::fs::read(&target).unwrap(), b"new content");

    // A second output of the same name in this process gets its own file.
    let (a, _fa) = PendingFile::create(&target).unwrap();
    let (b, _fb) = PendingFile::create(&target).unwrap();
    assert_ne!(a.writing_to(), b.writing_to());
}

/// Devices are written in place (never renamed over), directories
/// and nameless paths are refused with the path in the message.
#[test]
fn devices_in_place_directories_refused() {
    let (pending, _file) = PendingFile::create(Path::new("/dev/null")).unwrap();
    assert_eq!(pending.writing_to(), Path::new("/dev/null"));
    pending.commit().unwrap();
    assert!(Path::new("/dev/null").exists());

    let d = dir("devices");
    let err = PendingFile::create(&d).expect_err("a directory");
    assert!(err.to_string().contains("is a directory"), "{err}");
    assert!(err.to_string().contains("devices"), "{err}");
    assert!(PendingFile::create(Path::new("/")).is_err());

    // /dev/full: the write error reaches the caller.
    let err = write_file(Path::new("/dev/full"), |w| w.write_all(&[0; 1 << 17]))
        .expect_err("a full device");
    assert!(err.to_string().contains("/dev/full"), "{err}");
}

/// The same file by device and inode, however spelled: the same
/// path, `./` against absolute, a symlink, a hard link, stdin.
#[test]
fn an_output_that_is_an_input_is_refused() {
    let d = dir("same-file");
    let input = d.join("in.mcap");
    std::fs::write(&input, b"recording").unwrap();
    let link = d.join("link.mcap");
    std::os::unix::fs::symlink(&input, &link).unwrap();
    let hard = d.join("hard.mcap");
    std::fs::hard_link(&input, &hard).unwrap();
    let dotted = d.join(".").join("in.mcap");
    let other = d.join("other.mcap");
    let ins = [End::Path(&input)];
    for out in [&input, &dotted, &link, &hard] {
        let err = refuse_inputs_as_outputs(&ins, &[End::Path(out)])
            .err()
            .unwrap_or_else(|| panic!("{} accepted", out.display()));
        let text = err.to_string();
        assert!(matches!(err, ProtocolError::SameFile { .. }), "{text}");
        assert!(text.contains(&out.display().to_string()), "{text}");
        assert!(text.contains(&input.display().to_string()), "{text}");
    }
    // Another file, a file that does not exist yet, a device: fine.
    std::fs::write(&other, b"x").unwrap();
    for out in [&other, &d.join("new.mcap"), &PathBuf::from("/dev/null")] {
        refuse_inputs_as_outputs(&ins, &[End::Path(out)]).unwrap();
    }
    // The second of several outputs is checked too.
    assert!(refuse_inputs_as_outputs(&ins, &[End::Path(&other), End::Path(&hard)]).is_err());
    // `-` as output is stdout, `-` as input stdin: neither is `input` here.
    refuse_inputs_as_outputs(&[End::input("-")], &[End::Path(&input)]).unwrap();
    assert_eq!(std::fs::read(&input).unwrap(), b"recording");
}

/// Rows 1 and 3: an MCAP file sink replaces an existing file only when
/// finished; one dropped before writing anything (a run that failed at
/// set-up) leaves it as it was; a dropped one that wrote messages is
/// finished and moved into place (everything written stays readable).
#[test]
fn mcap_file_sink_replaces_the_old_file_only_when_finished() {
    let d = dir("sink");
    let target = d.join("run.mcap");
    std::fs::write(&target, b"old recording").unwrap();
    let msgs = recording(2, 3);

    drop(McapSink::create_file(&target).unwrap());
    assert_eq!(std::fs::read(&target).unwrap(), b"old recording");
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));

    let mut sink = McapSink::create_file(&target).unwrap();
    for m in &msgs {
        sink.write(m).unwrap();
    }
    assert_eq!(std::fs::read(&target).unwrap(), b"old recording");
    sink.finish().unwrap();
    let mut src = McapSource::open_file(&target).unwrap();
    assert_eq!(read_all(&mut src), msgs);

    std::fs::write(&target, b"old recording").unwrap();
    {
        let mut sink = McapSink::create_file(&target).unwrap();
        sink.write(&msgs[0]).unwrap();
    }
    let mut src = McapSource::open_file(&target).unwrap();
    assert_eq!(read_all(&mut src), msgs[..1]);
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// A directory given as a recording is refused when opened, naming
/// it, instead of failing at the first read after the outputs are open.
#[test]
fn a_directory_is_not_a_recording() {
    let d = dir("input-dir");
    let err = McapSource::open_file(&d).err().expect("a directory");
    assert!(err.to_string().contains("is a directory"), "{err}");
    assert!(err.to_string().contains("input-dir"), "{err}");
}
