//! One pair of traits, three ways to carry messages: MCAP file, MCAP stream
//! on a pipe, in-process channel.

pub mod channel;

use crate::{Message, ProtocolError};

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
