//! The consumer checks what a recording says before it relaxes anything:
//! every value refused names the header key or
//! the frame and the value, and ends the run with that status.

mod common;

use common::*;
use protocol::{Message, RecordingHeader};

fn status_of(msgs: Vec<Message>) -> String {
    let (out, summary) = run(msgs, &source(ALUMINA, &[]), 1);
    // The written summary says what the returned one says.
    match out.last() {
        Some(Message::Summary(s)) => assert_eq!(s.status, summary.status),
        other => panic!("the output does not end with a summary: {other:?}"),
    }
    summary.status.into()
}

fn with_header(h: RecordingHeader, frames: u64) -> Vec<Message> {
    let mut msgs = vec![Message::Header(h)];
    msgs.extend(synthetic_drying([5, 5, 10], 1e-8, frames));
    msgs
}

/// A header with keyframe_interval 0, or a force scale that is
/// not a positive finite number, is refused by key and value.
#[test]
fn header_values_are_checked() {
    let mut h = header([5, 5, 10], 1e-8);
    h.keyframe_interval = 0;
    let s = status_of(with_header(h, 2));
    assert!(s.contains("header: keyframe_interval = 0"), "{s}");
    for bad in [0.0, -1e-8, f64::INFINITY] {
        let s = status_of(with_header(header([5, 5, 10], bad), 2));
        assert!(
            s.contains(&format!("header: force_scale_n = {bad} N")),
            "{s}"
        );
    }
}

/// A frame whose time is negative or earlier than the previous
/// frame's, or whose saturation is outside 0..=1, is refused by frame
/// number and value; the frames before it are kept.
#[test]
fn frame_times_and_saturations_are_checked() {
    type Damage = fn(&mut protocol::ForceFrame);
    let cases: [(u64, Damage, &str); 4] = [
        (0, |f| f.time_s = -1.0, "frame 0: time_s = -1 s"),
        (
            2,
            |f| f.time_s = 0.5,
            "frame 2: time_s = 0.5 s is before the previous frame's 1 s",
        ),
        (1, |f| f.saturation = 7.0, "frame 1: saturation = 7"),
        (1, |f| f.saturation = -0.25, "frame 1: saturation = -0.25"),
    ];
    for (at, damage, needle) in cases {
        let mut msgs = with_header(header([5, 5, 10], 1e-8), 3);
        match &mut msgs[1 + at as usize] {
            Message::Forces(f) => damage(f),
            other => panic!("{other:?}"),
        }
        let (out, summary) = run(msgs, &source(ALUMINA, &[]), 1);
        assert!(
            summary.status.as_str().contains(needle),
            "{needle}: {}",
            summary.status
        );
        assert_eq!(
            summary.frames, at,
            "{needle}: the frames before it are kept"
        );
        assert_eq!(equilibria(&out).len() as u64, at);
    }
}

/// A recording with a header and no force frames (a consumer's
/// own output, a visualisation file) is refused by name, not reported
/// "complete" with 0 frames.
#[test]
fn a_recording_without_force_frames_is_refused() {
    let s = status_of(vec![Message::Header(header([5, 5, 10], 1e-8))]);
    assert!(s.contains("no force frames (/pnm/forces)"), "{s}");
    assert_ne!(s, "complete");
}
