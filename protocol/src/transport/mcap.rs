//! MCAP transport: a file (zstd chunks closed at the end of every frame
//! and every 1 MiB, see [`Chunking`], so that a killed writer's file reads
//! back up to its last frame; summary and indexes, so readers can seek) or
//! a stream on a non-seekable pipe (each message closed into
//! its own uncompressed chunk and flushed, so the reader downstream sees it
//! at once).
//!
//! Both write the same records; a captured stream is itself a valid MCAP
//! file with a summary. Every channel carries the schema record of
//! [`crate::schema`] and the metadata `protocol_version = "<major>.<minor>"`.
//!
//! The reader pulls bytes as it needs them ([`RawMessages`] over the
//! sans-io parser), so it never waits for the end of a live stream, and
//! its memory grows only with the bytes that arrive, not with the length a
//! record claims.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, Write};
use std::path::Path;
use std::sync::Arc;

use mcap::records::MessageHeader;
use mcap::sans_io::LinearReaderOptions;
use mcap::write::NoSeek;
use mcap::{McapError, WriteOptions};

use super::{MessageSink, MessageSource};
use crate::output::PendingFile;
use crate::schema::{self, TopicSchema};
use crate::{Message, PROTOCOL_VERSION, ProtocolError, codec};

/// Channel metadata key holding the writer's protocol version.
pub const VERSION_METADATA_KEY: &str = "protocol_version";

/// Buffer between the MCAP writer/reader and the OS: large enough that a
/// force frame of a few thousand particles is one system call.
const IO_BUFFER: usize = 1 << 20;

/// How a file sink cuts its messages into chunks (compressed, indexed,
/// CRC-checked units). A chunk is what survives a writer killed mid-run
/// (`kill -9`, the OOM killer, a full disk): the file it leaves under its
/// temporary name ([`crate::output::partial_path`]) reads back, with
/// [`McapSource`] or any MCAP reader, up to its last closed chunk, then
/// reports the recording truncated there.
///
/// Chunk boundaries depend only on the messages written, never on time, so
/// the same run writes the same bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Chunking {
    /// A chunk that holds more than this many bytes (uncompressed) is
    /// closed before the next message.
    pub max_bytes: u64,
    /// Also close the chunk at every [`MessageSink::checkpoint`]: the
    /// binaries mark the end of each frame, so a killed run loses at most
    /// the frame it was writing (a static-engine frame can take minutes;
    /// its records would otherwise wait in an open chunk).
    pub at_checkpoints: bool,
}

impl Chunking {
    /// The default size bound: 1 MiB, the mcap library's own default.
    pub const DEFAULT_MAX_BYTES: u64 = WriteOptions::DEFAULT_CHUNK_SIZE;

    /// The default: a chunk per frame, and per 1 MiB within a frame.
    pub const PER_FRAME: Chunking = Chunking {
        max_bytes: Self::DEFAULT_MAX_BYTES,
        at_checkpoints: true,
    };

    /// Chunks closed by size only: better compression of small frames (one
    /// zstd stream spans many of them), at the price of losing up to
    /// `max_bytes` of messages, however many frames that is, to a kill.
    pub fn by_size(max_bytes: u64) -> Self {
        Chunking {
            max_bytes,
            at_checkpoints: false,
        }
    }

    /// Parses a command-line value: `frame` ([`Self::PER_FRAME`]) or a size
    /// ([`Self::by_size`]) in bytes, with an optional `KiB` or `MiB`
    /// suffix (`256KiB`, `4MiB`).
    pub fn parse(text: &str) -> Result<Self, ChunkingError> {
        let t = text.trim();
        if t == "frame" {
            return Ok(Self::PER_FRAME);
        }
        let (digits, unit) = if let Some(d) = t.strip_suffix("MiB") {
            (d, 1u64 << 20)
        } else if let Some(d) = t.strip_suffix("KiB") {
            (d, 1 << 10)
        } else {
            (t, 1)
        };
        let bytes = digits
            .trim()
            .parse::<u64>()
            .ok()
            .and_then(|n| n.checked_mul(unit))
            .filter(|&n| (1..=MAX_CHUNK_BYTES).contains(&n));
        bytes.map(Self::by_size).ok_or_else(|| ChunkingError {
            text: text.to_string(),
        })
    }
}

/// A `--chunks` value [`Chunking::parse`] refuses.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "chunking {text:?}: expected `frame` or a size from 1 byte to {} MiB \
     (e.g. 4MiB, 256KiB, 65536)",
    MAX_CHUNK_BYTES >> 20
)]
pub struct ChunkingError {
    /// The value as given.
    pub text: String,
}

impl Default for Chunking {
    fn default() -> Self {
        Self::PER_FRAME
    }
}

/// Largest size bound [`Chunking::parse`] accepts: a reader holds a whole
/// decompressed chunk in memory and refuses one above [`MAX_RECORD_BYTES`].
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Largest record (or decompressed chunk) the reader accepts. Without a
/// limit a damaged length field makes the mcap reader panic or try to
/// allocate exabytes; 1 GiB is ~40 times a contact-force snapshot of a
/// million-particle lattice.
pub const MAX_RECORD_BYTES: usize = 1 << 30;

trait WriteSeek: Write + Seek + Send {}
impl<T: Write + Seek + Send> WriteSeek for T {}

type Writer = mcap::Writer<Box<dyn WriteSeek>>;

/// Writes messages as an MCAP file or stream.
///
/// `finish` writes the summary and footer. A file is written under a
/// temporary name and renamed into place by `finish`
/// ([`crate::output::PendingFile`]): until then a file of that name keeps
/// its old content. A sink dropped without `finish` (an error path, a
/// panic unwinding) finishes itself in `Drop` if it has written a message,
/// so the file is a complete MCAP of everything written; one that has
/// written nothing (a run that failed at set-up) is discarded. After a
/// failed write the target is left untouched and the temporary file is
/// kept (the error names it). Only a killed process (SIGKILL, the OOM
/// killer, power loss) leaves an unfinished recording, under the temporary
/// name ([`crate::output::partial_path`]): a file then reads back as
/// truncated after its last closed chunk ([`Chunking`]: by default at most
/// the frame being written is lost), a stream after its last complete
/// message.
pub struct McapSink {
    name: String,
    writer: Option<Writer>,
    /// The file's rename into place; `None` for a stream.
    pending: Option<PendingFile>,
    state: SinkState,
    /// Close a chunk and flush after every message (streams).
    flush_each: bool,
    chunking: Chunking,
    /// A message has been written since the last chunk was closed.
    chunk_open: bool,
    channels: HashMap<&'static str, u16>,
    written: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SinkState {
    Open,
    /// A write failed; the mcap writer may be half-way through a record, so
    /// nothing more is attempted on it.
    Failed,
    Finished,
}

impl McapSink {
    /// A seekable MCAP file: zstd chunks ([`Chunking::PER_FRAME`]), summary
    /// with chunk and message indexes.
    pub fn create_file(path: &Path) -> Result<Self, ProtocolError> {
        Self::create_file_with(path, Chunking::default())
    }

    /// [`Self::create_file`] with chunks closed by size only
    /// ([`Chunking::by_size`], bytes uncompressed).
    pub fn create_file_with_chunk_size(
        path: &Path,
        chunk_size: u64,
    ) -> Result<Self, ProtocolError> {
        Self::create_file_with(path, Chunking::by_size(chunk_size))
    }

    /// [`Self::create_file`] with another [`Chunking`]. Smaller chunks lose
    /// less to a killed writer and let a reader seek more finely, at some
    /// cost in compression (`benches/transport.rs` measures it).
    pub fn create_file_with(path: &Path, chunking: Chunking) -> Result<Self, ProtocolError> {
        let name = path.display().to_string();
        let (pending, file) = PendingFile::create(path)?;
        let out: Box<dyn WriteSeek> = Box::new(BufWriter::with_capacity(IO_BUFFER, file));
        let writer = write_options(Some(mcap::Compression::Zstd))
            .chunk_size(Some(chunking.max_bytes))
            .create(out)
            .map_err(|e| write_error(&name, e))?;
        let mut sink = Self::new(name, writer, false);
        sink.chunking = chunking;
        sink.pending = Some(pending);
        Ok(sink)
    }

    /// An MCAP stream on a non-seekable writer (a pipe, stdout). Every
    /// message is closed into its own (uncompressed) chunk and flushed, so a
    /// reader at the other end receives it immediately and an interruption
    /// loses at most the message being written. `name` appears in errors.
    /// Pass a buffered writer: the sink writes each message in several
    /// pieces and flushes once per message.
    pub fn stream(w: Box<dyn Write + Send>, name: &str) -> Result<Self, ProtocolError> {
        let out: Box<dyn WriteSeek> = Box::new(NoSeek::new(w));
        // Uncompressed: each message is a chunk of its own, which zstd
        // compresses poorly (2.8x larger than the same frames in a file)
        // and 5 to 10 times slower than copying (benches/transport.rs); a
        // pipe between two local processes does not need the bytes saved.
        // Still chunked, so a captured stream has chunk and message indexes.
        let writer = write_options(None)
            .disable_seeking(true)
            .create(out)
            .map_err(|e| write_error(name, e))?;
        Ok(Self::new(name.into(), writer, true))
    }

    /// MCAP stream on this process's standard output.
    pub fn stdout() -> Result<Self, ProtocolError> {
        Self::stream(
            Box::new(BufWriter::with_capacity(IO_BUFFER, raw_stdout())),
            STDOUT,
        )
    }

    fn new(name: String, writer: Writer, flush_each: bool) -> Self {
        Self {
            name,
            writer: Some(writer),
            pending: None,
            state: SinkState::Open,
            flush_each,
            chunking: Chunking::PER_FRAME,
            chunk_open: false,
            channels: HashMap::new(),
            written: 0,
        }
    }

    /// Messages written so far.
    pub fn written(&self) -> u64 {
        self.written
    }

    /// Where this sink writes (path or stream name).
    pub fn name(&self) -> &str {
        &self.name
    }

    fn open_writer(&mut self) -> Result<&mut Writer, ProtocolError> {
        let why = match self.state {
            SinkState::Open => return Ok(self.writer.as_mut().expect("open sink has a writer")),
            SinkState::Failed => "an earlier write failed",
            SinkState::Finished => "the recording is already finished",
        };
        Err(ProtocolError::Io {
            path: self.name.clone(),
            source: io::Error::other(format!("cannot write: {why}")),
        })
    }

    fn channel_id(&mut self, topic: &'static str) -> Result<u16, ProtocolError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let spec = schema::for_topic(topic).ok_or_else(|| ProtocolError::Encode {
            path: self.name.clone(),
            topic: topic.into(),
            reason: "topic has no schema record".into(),
        })?;
        let writer = self.open_writer()?;
        let metadata = BTreeMap::from([(VERSION_METADATA_KEY.to_string(), version_string())]);
        let added = writer
            .add_schema(spec.name, spec.encoding(), spec.text.as_bytes())
            .and_then(|schema_id| {
                writer.add_channel(schema_id, topic, spec.message_encoding(), &metadata)
            });
        match added {
            Ok(id) => {
                self.channels.insert(topic, id);
                Ok(id)
            }
            Err(e) => {
                let e = write_error(&self.name, e);
                Err(self.failed(e))
            }
        }
    }

    fn write_inner(&mut self, msg: &Message) -> Result<(), ProtocolError> {
        // Encoding first: a message that cannot be encoded leaves the
        // recording untouched and the sink usable.
        let data = codec::encode(msg).map_err(|e| e.located(&self.name, self.written))?;
        let channel_id = self.channel_id(msg.topic())?;
        let log_time = msg.log_time_ns();
        let header = MessageHeader {
            channel_id,
            // The recording-wide message index: unique and increasing per
            // channel, as MCAP asks, and the number errors report.
            sequence: u32::try_from(self.written).unwrap_or(u32::MAX),
            log_time,
            publish_time: log_time,
        };
        let flush_each = self.flush_each;
        let name = self.name.clone();
        let writer = self.open_writer()?;
        let result = writer
            .write_to_known_channel(&header, &data)
            .and_then(|()| if flush_each { writer.flush() } else { Ok(()) });
        if let Err(e) = result {
            return Err(self.failed(write_error(&name, e)));
        }
        self.written += 1;
        self.chunk_open = !flush_each;
        Ok(())
    }

    /// Closes the open chunk and hands the file everything written: from
    /// here on a killed process cannot lose it.
    fn close_chunk(&mut self) -> Result<(), ProtocolError> {
        if !self.chunk_open {
            return Ok(());
        }
        let name = self.name.clone();
        let writer = self.open_writer()?;
        if let Err(e) = writer.flush() {
            return Err(self.failed(write_error(&name, e)));
        }
        self.chunk_open = false;
        Ok(())
    }

    /// Marks the sink failed (nothing more is attempted on it) and leaves
    /// the target untouched; the error names where what was written is.
    fn failed(&mut self, e: ProtocolError) -> ProtocolError {
        self.state = SinkState::Failed;
        let Some(kept) = self.pending.take().and_then(PendingFile::keep) else {
            return e;
        };
        match e {
            ProtocolError::Io { path, source } => ProtocolError::Io {
                source: io::Error::new(
                    source.kind(),
                    format!(
                        "{source} ({path} is left as it was; what was written is in {})",
                        kept.display()
                    ),
                ),
                path,
            },
            other => other,
        }
    }
}

impl MessageSink for McapSink {
    fn write(&mut self, msg: &Message) -> Result<(), ProtocolError> {
        self.write_inner(msg)
    }

    fn checkpoint(&mut self) -> Result<(), ProtocolError> {
        if self.chunking.at_checkpoints {
            self.close_chunk()
        } else {
            Ok(())
        }
    }

    fn finish(&mut self) -> Result<(), ProtocolError> {
        match self.state {
            SinkState::Finished => return Ok(()),
            SinkState::Failed => {
                return Err(ProtocolError::Io {
                    path: self.name.clone(),
                    source: io::Error::other("cannot finish: an earlier write failed"),
                });
            }
            SinkState::Open => {}
        }
        let mut writer = self.writer.take().expect("open sink has a writer");
        let done = writer
            .finish()
            .map_err(|e| write_error(&self.name, e))
            .and_then(|_| {
                writer
                    .into_inner()
                    .flush()
                    .map_err(|source| ProtocolError::Io {
                        path: self.name.clone(),
                        source,
                    })
            });
        if let Err(e) = done {
            return Err(self.failed(e));
        }
        // Whatever happens below, the writer is not touched again.
        self.state = SinkState::Finished;
        match self.pending.take() {
            Some(pending) => pending.commit(),
            None => Ok(()),
        }
    }
}

impl Drop for McapSink {
    fn drop(&mut self) {
        // A file sink that has written nothing belongs to a run that failed
        // before it began: it is not finished, so an existing file of this
        // name keeps its content (dropping the pending file removes the
        // temporary one).
        if self.state == SinkState::Open
            && (self.written > 0 || self.pending.is_none())
            && let Err(e) = self.finish()
        {
            // Drop cannot return the error; losing it silently would hide
            // an incomplete recording.
            crate::stdio::report(
                "protocol",
                &format_args!("finishing {} on drop failed: {e}", self.name),
            );
        }
    }
}

/// Options shared by files and streams. `compression_threads(0)`: zstd
/// compresses on the writing thread; background workers were no faster on
/// this 2-core machine (see `benches/transport.rs`) and would compete with
/// the simulation for the cores.
fn write_options(compression: Option<mcap::Compression>) -> WriteOptions {
    WriteOptions::new()
        .compression(compression)
        .compression_threads(0)
        .library(concat!(
            "protocol/",
            env!("CARGO_PKG_VERSION"),
            " (mcap-rs)"
        ))
}

fn version_string() -> String {
    format!("{}.{}", PROTOCOL_VERSION.major, PROTOCOL_VERSION.minor)
}

fn write_error(name: &str, e: McapError) -> ProtocolError {
    let source = match e {
        McapError::Io(source) => source,
        other => io::Error::other(other),
    };
    ProtocolError::Io {
        path: name.into(),
        source,
    }
}

pub(crate) const STDOUT: &str = "<stdout>";
pub(crate) const STDIN: &str = "<stdin>";

/// Standard output without std's line buffering (which would split binary
/// data at every newline byte): a duplicate of fd 1 on Unix.
fn raw_stdout() -> Box<dyn Write + Send> {
    #[cfg(unix)]
    {
        use std::os::fd::AsFd;
        if let Ok(fd) = io::stdout().as_fd().try_clone_to_owned() {
            return Box::new(File::from(fd));
        }
    }
    Box::new(io::stdout())
}

fn raw_stdin() -> Box<dyn Read + Send> {
    #[cfg(unix)]
    {
        use std::os::fd::AsFd;
        if let Ok(fd) = io::stdin().as_fd().try_clone_to_owned() {
            return Box::new(File::from(fd));
        }
    }
    Box::new(io::stdin())
}

/// Reads messages from an MCAP file or stream, as they arrive.
///
/// Messages on topics this build does not know are skipped (a newer minor
/// version may add topics). After the first error the source ends: every
/// error names the recording, and where it can the topic and the message
/// index (0-based, recording order).
pub struct McapSource {
    name: String,
    reader: RawMessages<Box<dyn Read + Send>>,
    /// Complete messages read from the recording, including skipped ones.
    seen: u64,
    /// Channels already checked against the expected schema record.
    checked: HashMap<u16, &'static TopicSchema>,
    done: bool,
}

impl McapSource {
    pub fn open_file(path: &Path) -> Result<Self, ProtocolError> {
        let name = path.display().to_string();
        let io_error = |source| ProtocolError::Io {
            path: name.clone(),
            source,
        };
        let file = crate::interrupt::open_waiting(path, false).map_err(io_error)?;
        // Opening a directory succeeds; only the first read would fail.
        if file.metadata().map_err(io_error)?.is_dir() {
            return Err(io_error(io::Error::new(
                io::ErrorKind::IsADirectory,
                "is a directory, not a recording",
            )));
        }
        Ok(Self::from_reader(
            Box::new(BufReader::with_capacity(IO_BUFFER, file)),
            &name,
        ))
    }

    /// Reads from any byte source, e.g. a pipe; `name` appears in errors.
    /// Wrap an unbuffered reader in a `BufReader` for speed: a buffered
    /// reader still returns whatever has arrived without waiting to fill.
    pub fn from_reader(r: Box<dyn Read + Send>, name: &str) -> Self {
        Self {
            name: name.into(),
            reader: RawMessages::new(r, read_options()),
            seen: 0,
            checked: HashMap::new(),
            done: false,
        }
    }

    /// MCAP stream on this process's standard input.
    pub fn stdin() -> Self {
        Self::from_reader(
            Box::new(BufReader::with_capacity(IO_BUFFER, raw_stdin())),
            STDIN,
        )
    }

    fn next_inner(&mut self) -> Option<Result<Message, ProtocolError>> {
        loop {
            let raw = match self.reader.next()? {
                Ok(raw) => raw,
                Err(e) => return Some(Err(read_error(&self.name, self.seen, e))),
            };
            let index = self.seen;
            self.seen += 1;
            let spec = match self.check_channel(&raw.channel, index) {
                Ok(Some(spec)) => spec,
                Ok(None) => continue,
                Err(e) => return Some(Err(e)),
            };
            if let Err(e) = self.check_sequence(&raw, index) {
                return Some(Err(e));
            }
            return Some(
                codec::decode(spec.topic, &raw.data).map_err(|e| e.located(&self.name, index)),
            );
        }
    }

    /// [`McapSink`] numbers messages with their recording-wide index. The
    /// mcap reader skips records it does not recognise, so a chunk whose
    /// opcode byte is damaged would vanish without an error; on channels
    /// written by this crate (they carry [`VERSION_METADATA_KEY`]) a
    /// sequence number other than the index reveals the gap.
    fn check_sequence(
        &self,
        raw: &mcap::Message<'static>,
        index: u64,
    ) -> Result<(), ProtocolError> {
        if !raw.channel.metadata.contains_key(VERSION_METADATA_KEY) {
            return Ok(());
        }
        let expected = u32::try_from(index).unwrap_or(u32::MAX);
        if raw.sequence == expected || expected == u32::MAX {
            return Ok(());
        }
        Err(ProtocolError::BadMcap {
            path: self.name.clone(),
            reason: format!(
                "topic {}: message {index} carries sequence number {} (records are missing \
                 or out of order: a damaged or edited recording)",
                raw.channel.topic, raw.sequence
            ),
        })
    }

    /// The schema record of a known topic, checked once per channel;
    /// `None` for a topic this build does not know.
    fn check_channel(
        &mut self,
        channel: &Arc<mcap::Channel<'static>>,
        index: u64,
    ) -> Result<Option<&'static TopicSchema>, ProtocolError> {
        if let Some(spec) = self.checked.get(&channel.id) {
            return Ok(Some(spec));
        }
        let Some(spec) = schema::for_topic(&channel.topic) else {
            return Ok(None);
        };
        let unexpected = |found: String, expected: String| ProtocolError::UnexpectedSchema {
            path: self.name.clone(),
            topic: channel.topic.clone(),
            sequence: index,
            found,
            expected,
        };
        let (found_name, found_encoding) = match &channel.schema {
            Some(s) => (s.name.as_str(), s.encoding.as_str()),
            None => ("", ""),
        };
        if found_name != spec.name || found_encoding != spec.encoding() {
            return Err(unexpected(
                format!("{found_name} ({found_encoding})"),
                format!("{} ({})", spec.name, spec.encoding()),
            ));
        }
        if channel.message_encoding != spec.message_encoding() {
            return Err(unexpected(
                format!("message encoding {}", channel.message_encoding),
                format!("message encoding {}", spec.message_encoding()),
            ));
        }
        if let Some(v) = channel.metadata.get(VERSION_METADATA_KEY) {
            let major = v.split('.').next().and_then(|m| m.parse::<u16>().ok());
            match major {
                Some(m) => codec::check_major(m).map_err(|e| e.located(&self.name, index))?,
                None => {
                    return Err(ProtocolError::BadMcap {
                        path: self.name.clone(),
                        reason: format!(
                            "topic {}: channel metadata {VERSION_METADATA_KEY} = {v:?} is not \
                             <major>.<minor>",
                            channel.topic
                        ),
                    });
                }
            }
        }
        self.checked.insert(channel.id, spec);
        Ok(Some(spec))
    }
}

impl MessageSource for McapSource {
    fn next_message(&mut self) -> Option<Result<Message, ProtocolError>> {
        if self.done {
            return None;
        }
        let next = self.next_inner();
        if !matches!(next, Some(Ok(_))) {
            self.done = true;
        }
        next
    }
}

/// Largest read handed to the parser at once. The parser asks for a
/// whole record (or chunk) at a time, up to [`MAX_RECORD_BYTES`]; giving
/// it the bytes in steps of this size means a damaged length field in a
/// small file costs what the file holds, not the 1 GiB it claims
/// (`mcap::io::MessageReader` zero-fills the full claim first: ~1 s and
/// 1 GiB for a 30 KB file, found by `tests/fuzz_mcap.rs`).
const READ_STEP: usize = 1 << 20;

/// Messages of an MCAP file or stream in file order, with their channels,
/// pulled from `source` as the parser needs them: `mcap::io::MessageReader`
/// with memory bounded by the bytes read (at most 1 MiB is handed to the
/// parser at a time, however long the record it reads claims to be). Every
/// message is yielded as soon as its record (or chunk) is complete; nothing
/// is yielded after the first error.
pub struct RawMessages<R> {
    source: R,
    reader: mcap::sans_io::MessageReader,
    done: bool,
}

impl<R: Read> RawMessages<R> {
    pub fn new(source: R, options: LinearReaderOptions) -> Self {
        Self {
            source,
            reader: mcap::sans_io::MessageReader::new_with_options(options),
            done: false,
        }
    }
}

impl<R: Read> Iterator for RawMessages<R> {
    type Item = Result<mcap::Message<'static>, McapError>;

    fn next(&mut self) -> Option<Self::Item> {
        use mcap::sans_io::MessageReadEvent;
        if self.done {
            return None;
        }
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(MessageReadEvent::ReadRequest(need)) => {
                    let want = need.clamp(1, READ_STEP);
                    // Retry on `Interrupted` before `notify_read`: notifying
                    // zero bytes means the end of the input.
                    let read = loop {
                        match self.source.read(self.reader.insert(want)) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                            Err(e) => {
                                self.done = true;
                                return Some(Err(e.into()));
                            }
                        }
                    };
                    self.reader.notify_read(read);
                }
                Ok(MessageReadEvent::Message(m)) => return Some(Ok(m)),
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
        self.done = true;
        None
    }
}

/// Options of every reader of recordings (this crate's and `inspect`'s):
/// the record length limit and every CRC checked.
///
/// The mcap reader checks no CRC by default. Chunk CRCs are checked
/// *before* any message of the chunk is handed out, so a damaged message is
/// never delivered; the data and summary CRCs catch damage elsewhere.
pub fn read_options() -> LinearReaderOptions {
    LinearReaderOptions::default()
        .with_record_length_limit(MAX_RECORD_BYTES)
        .with_prevalidate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
}

fn read_error(name: &str, seen: u64, e: McapError) -> ProtocolError {
    // A recording that stops short is what a writer killed mid-run leaves
    // (kill -9, the OOM killer): its temporary file reads back up to the
    // last chunk it closed, by default the last complete frame.
    let cut_short = if crate::output::is_partial_path(Path::new(name)) {
        format!(
            " (the temporary file of a run that was killed before it finished: \
             its {seen} messages before the cut are intact)"
        )
    } else {
        String::new()
    };
    let truncated = |reason: String| ProtocolError::Truncated {
        path: name.into(),
        after: seen,
        reason: format!("{reason}{cut_short}"),
    };
    match e {
        McapError::UnexpectedEof => {
            truncated("the recording ends in the middle of a record".into())
        }
        // What a killed file writer leaves: the last chunk's header is still
        // the placeholder (length and CRC 0) written before its messages.
        // Damage inside a finished chunk fails its CRC first.
        McapError::UnexpectedEoc => truncated("the last chunk is incomplete".into()),
        McapError::Io(source) if source.kind() == io::ErrorKind::UnexpectedEof => {
            truncated(source.to_string())
        }
        McapError::Io(source) => ProtocolError::Io {
            path: name.into(),
            source,
        },
        McapError::BadMagic => ProtocolError::BadMcap {
            path: name.into(),
            reason: format!(
                "bad magic bytes after {seen} messages (not an MCAP recording, or a damaged end)"
            ),
        },
        other => ProtocolError::BadMcap {
            path: name.into(),
            reason: format!("after {seen} messages: {other}"),
        },
    }
}
