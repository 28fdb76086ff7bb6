//! One pair of traits, three ways to carry messages: MCAP file, MCAP stream
//! on a pipe, in-process channel.

pub mod channel;
pub mod mcap;

use std::path::Path;

use crate::{Message, ProtocolError};

pub use self::channel::{ChannelSink, ChannelSource, channel};
pub use self::mcap::{McapSink, McapSource};

/// A sink for a command-line target: `-` = MCAP stream on stdout, anything
/// else = MCAP file at that path.
pub fn open_sink(target: &str) -> Result<Box<dyn MessageSink>, ProtocolError> {
    Ok(if target == "-" {
        Box::new(McapSink::stdout()?)
    } else {
        Box::new(McapSink::create_file(Path::new(target))?)
    })
}

/// A source for a command-line target: `-` = MCAP stream on stdin, anything
/// else = MCAP file at that path.
pub fn open_source(target: &str) -> Result<Box<dyn MessageSource>, ProtocolError> {
    Ok(if target == "-" {
        Box::new(McapSource::stdin())
    } else {
        Box::new(McapSource::open_file(Path::new(target))?)
    })
}

/// Somewhere messages go. `finish` must be called to complete the output;
/// a sink dropped without `finish` still leaves everything written readable.
pub trait MessageSink: Send {
    fn write(&mut self, msg: &Message) -> Result<(), ProtocolError>;
    fn finish(&mut self) -> Result<(), ProtocolError>;
}

/// Somewhere messages come from, in recording order. `None` = clean end.
pub trait MessageSource: Send {
    fn next_message(&mut self) -> Option<Result<Message, ProtocolError>>;
}

impl<S: MessageSink + ?Sized> MessageSink for Box<S> {
    fn write(&mut self, msg: &Message) -> Result<(), ProtocolError> {
        (**self).write(msg)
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
