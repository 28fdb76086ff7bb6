//! Two sinks that carry nothing anywhere: one that keeps every message in
//! memory (tests, in-process use) and one that discards them (benchmarks
//! measure physics, not I/O).

use crate::{Message, ProtocolError};

use super::MessageSink;

/// Keeps every message, in order.
#[derive(Debug, Default)]
pub struct MemorySink {
    pub messages: Vec<Message>,
    pub finished: bool,
}

impl MessageSink for MemorySink {
    fn write(&mut self, msg: &Message) -> Result<(), ProtocolError> {
        self.messages.push(msg.clone());
        Ok(())
    }
    fn finish(&mut self) -> Result<(), ProtocolError> {
        self.finished = true;
        Ok(())
    }
}

/// Discards everything; counts what it was given.
#[derive(Debug, Default)]
pub struct NullSink {
    pub messages: u64,
}

impl MessageSink for NullSink {
    fn write(&mut self, _msg: &Message) -> Result<(), ProtocolError> {
        self.messages += 1;
        Ok(())
    }
    fn finish(&mut self) -> Result<(), ProtocolError> {
        Ok(())
    }
}
