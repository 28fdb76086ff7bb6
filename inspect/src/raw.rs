//! Topic-level reading of any MCAP file: every message with its channel,
//! whether or not this build knows the topic (used by `info` to count
//! everything, and by `scene` to copy a recording record for record).

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use protocol::transport::mcap::{RawMessages, read_options};

use crate::{InspectError, Result};

/// Calls `f` with every message of the file at `path`, in file order.
/// Chunk, data and summary CRCs are checked as the protocol reader does.
/// A recording that stops short is an error here; [`for_each_complete_message`]
/// reads what comes before the cut.
pub fn for_each_message(
    path: &Path,
    f: impl FnMut(mcap::Message<'static>) -> Result<()>,
) -> Result<()> {
    match for_each_complete_message(path, f)? {
        None => Ok(()),
        Some(cut) => Err(InspectError::mcap(path.display(), cut)),
    }
}

/// [`for_each_message`], except that a recording which stops short (what
/// `kill -9`, the OOM killer or a full disk leave: no summary section, the
/// last chunk cut) is not an error: `f` sees every complete message before
/// the cut, and the cut is returned (`Some(reason)`; `None` for a complete
/// file). Damage (a bad CRC, bad magic bytes) is still an error.
pub fn for_each_complete_message(
    path: &Path,
    mut f: impl FnMut(mcap::Message<'static>) -> Result<()>,
) -> Result<Option<String>> {
    let file = File::open(path).map_err(|e| InspectError::io(path, e))?;
    let reader = RawMessages::new(BufReader::with_capacity(1 << 20, file), read_options());
    for (seen, m) in reader.enumerate() {
        let m = match m {
            Ok(m) => m,
            Err(e) if is_cut(&e) => {
                return Ok(Some(format!("truncated after {seen} messages: {e}")));
            }
            Err(e) => {
                return Err(InspectError::mcap(
                    path.display(),
                    format!("not a readable MCAP recording after {seen} messages: {e}"),
                ));
            }
        };
        f(m)?;
    }
    Ok(None)
}

/// The errors of a recording that stops short rather than of damage.
fn is_cut(e: &mcap::McapError) -> bool {
    match e {
        mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc => true,
        mcap::McapError::Io(io) => io.kind() == std::io::ErrorKind::UnexpectedEof,
        _ => false,
    }
}
