//! Topic-level reading of any MCAP file: every message with its channel,
//! whether or not this build knows the topic (used by `info` to count
//! everything, and by `scene` to copy a recording record for record).

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use mcap::sans_io::LinearReaderOptions;
use protocol::transport::mcap::MAX_RECORD_BYTES;

use crate::{InspectError, Result};

/// Calls `f` with every message of the file at `path`, in file order.
/// Chunk, data and summary CRCs are checked as the protocol reader does.
pub fn for_each_message(
    path: &Path,
    mut f: impl FnMut(mcap::Message<'static>) -> Result<()>,
) -> Result<()> {
    let file = File::open(path).map_err(|e| InspectError::io(path, e))?;
    let options = LinearReaderOptions::default()
        .with_record_length_limit(MAX_RECORD_BYTES)
        .with_prevalidate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true);
    let reader =
        mcap::io::MessageReader::new_with_options(BufReader::with_capacity(1 << 20, file), options);
    for (seen, m) in reader.enumerate() {
        let m = m.map_err(|e| {
            let what = match e {
                mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc => "truncated",
                _ => "not a readable MCAP recording",
            };
            InspectError::mcap(path.display(), format!("{what} after {seen} messages: {e}"))
        })?;
        f(m)?;
    }
    Ok(())
}
