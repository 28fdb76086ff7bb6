//! Reading whole recordings back for comparison.

use std::path::Path;

use protocol::transport::mcap::McapSource;
use protocol::{BondBreak, Message, MessageSource, RunSummary};

/// Every message of an MCAP file, in order; panics with the reader's error
/// (tests want to see it).
pub fn read_all(path: &Path) -> Vec<Message> {
    let mut src =
        McapSource::open_file(path).unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    read_source(&mut src)
}

/// Every message a source yields, panicking on the first error.
pub fn read_source(src: &mut dyn MessageSource) -> Vec<Message> {
    let mut out = Vec::new();
    while let Some(m) = src.next_message() {
        out.push(m.unwrap_or_else(|e| panic!("read: {e}")));
    }
    out
}

pub fn bond_breaks(msgs: &[Message]) -> Vec<BondBreak> {
    msgs.iter()
        .filter_map(|m| match m {
            Message::BondBreak(b) => Some(b.clone()),
            _ => None,
        })
        .collect()
}

/// Frames whose equilibrium report says they did not converge.
pub fn unconverged_frames(msgs: &[Message]) -> usize {
    msgs.iter()
        .filter(|m| matches!(m, Message::Equilibrium(e) if !e.converged))
        .count()
}

pub fn summary(msgs: &[Message]) -> Option<RunSummary> {
    msgs.iter().rev().find_map(|m| match m {
        Message::Summary(s) => Some(s.clone()),
        _ => None,
    })
}
