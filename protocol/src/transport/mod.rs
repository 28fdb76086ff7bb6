//! One pair of traits, three ways to carry messages: MCAP file, MCAP stream
//! on a pipe, in-process channel (plus two in-memory sinks for tests and
//! benchmarks).

pub mod channel;
pub mod mcap;
pub mod memory;

use std::io::IsTerminal;
use std::path::Path;

use crate::{Message, ProtocolError};

pub use self::channel::{ChannelSink, ChannelSource, channel};
pub use self::mcap::{Chunking, ChunkingError, McapSink, McapSource};
pub use self::memory::{MemorySink, NullSink};

/// A sink for a command-line target: `-` = MCAP stream on stdout, anything
/// else = MCAP file at that path (written under a temporary name and
/// renamed into place when finished, see [`McapSink`]). Refuses `-` when
/// stdout is a terminal (binary on a screen helps nobody; redirect it or
/// name a file) or was closed at start-up (the recording would go nowhere,
/// see [`crate::stdio::stdout_closed`]).
pub fn open_sink(target: &str) -> Result<Box<dyn MessageSink>, ProtocolError> {
    open_sink_with(target, Chunking::default())
}

/// [`open_sink`] with the chunking of a file target (a stream closes a
/// chunk after every message whatever `chunking` says).
pub fn open_sink_with(
    target: &str,
    chunking: Chunking,
) -> Result<Box<dyn MessageSink>, ProtocolError> {
    Ok(if target == "-" {
        refuse_terminal(std::io::stdout().is_terminal(), self::mcap::STDOUT)?;
        if crate::stdio::stdout_closed() {
            return Err(ProtocolError::Io {
                path: self::mcap::STDOUT.into(),
                source: std::io::Error::other(
                    "is closed (or /dev/null opened read-write, which is how a closed stdout \
                     looks): `-` would write the recording nowhere; redirect stdout to a file \
                     or pipe, or give a file path (--out /dev/null to discard it)",
                ),
            });
        }
        Box::new(McapSink::stdout()?)
    } else {
        Box::new(McapSink::create_file_with(Path::new(target), chunking)?)
    })
}

/// A source for a command-line target: `-` = MCAP stream on stdin, anything
/// else = MCAP file at that path. Refuses `-` when stdin is a terminal
/// (it would wait forever for a recording nobody types).
pub fn open_source(target: &str) -> Result<Box<dyn MessageSource>, ProtocolError> {
    Ok(if target == "-" {
        refuse_terminal(std::io::stdin().is_terminal(), self::mcap::STDIN)?;
        Box::new(McapSource::stdin())
    } else {
        Box::new(McapSource::open_file(Path::new(target))?)
    })
}

/// Somewhere messages go. `finish` must be called to complete the output;
/// a sink dropped without `finish` still leaves everything written readable.
pub trait MessageSink: Send {
    fn write(&mut self, msg: &Message) -> Result<(), ProtocolError>;
    /// Marks a point worth surviving a crash at (the binaries call it at
    /// the end of every frame): an MCAP file closes its chunk here
    /// ([`Chunking::at_checkpoints`]), so that after a `kill -9` every
    /// message written before the last checkpoint reads back. Sinks with
    /// nothing to secure do nothing.
    fn checkpoint(&mut self) -> Result<(), ProtocolError> {
        Ok(())
    }
    fn finish(&mut self) -> Result<(), ProtocolError>;
}

/// Somewhere messages come from, in recording order. `None` = clean end.
pub trait MessageSource: Send {
    fn next_message(&mut self) -> Option<Result<Message, ProtocolError>>;
}

fn refuse_terminal(is_terminal: bool, name: &str) -> Result<(), ProtocolError> {
    if is_terminal {
        return Err(ProtocolError::Io {
            path: name.into(),
            source: std::io::Error::other(
                "is a terminal, not a pipe: `-` carries a binary MCAP stream; \
                 redirect it or give a file path",
            ),
        });
    }
    Ok(())
}

impl<S: MessageSink + ?Sized> MessageSink for Box<S> {
    fn write(&mut self, msg: &Message) -> Result<(), ProtocolError> {
        (**self).write(msg)
    }
    fn checkpoint(&mut self) -> Result<(), ProtocolError> {
        (**self).checkpoint()
    }
    fn finish(&mut self) -> Result<(), ProtocolError> {
        (**self).finish()
    }
}

impl<S: MessageSource + ?Sized> MessageSource for Box<S> {
    fn next_message(&mut self) -> Option<Result<Message, ProtocolError>> {
        (**self).next_message()
    }
}
