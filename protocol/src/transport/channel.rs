//! In-process transport: a bounded crossbeam channel. A full channel blocks
//! the writer (back-pressure), so a fast producer cannot outrun the consumer's
//! memory.

use crossbeam_channel::{Receiver, Sender, bounded};

use super::{MessageSink, MessageSource};
use crate::{Message, ProtocolError};

const NAME: &str = "<channel>";

pub struct ChannelSink {
    tx: Option<Sender<Message>>,
}

pub struct ChannelSource {
    rx: Receiver<Message>,
}

/// A connected sink/source pair holding at most `capacity` messages in flight.
pub fn channel(capacity: usize) -> (ChannelSink, ChannelSource) {
    let (tx, rx) = bounded(capacity.max(1));
    (ChannelSink { tx: Some(tx) }, ChannelSource { rx })
}

impl MessageSink for ChannelSink {
    fn write(&mut self, msg: &Message) -> Result<(), ProtocolError> {
        let tx = self
            .tx
            .as_ref()
            .ok_or(ProtocolError::Disconnected { path: NAME.into() })?;
        tx.send(msg.clone())
            .map_err(|_| ProtocolError::Disconnected { path: NAME.into() })
    }

    fn finish(&mut self) -> Result<(), ProtocolError> {
        // Dropping the sender is the end-of-stream mark.
        self.tx = None;
        Ok(())
    }
}

impl MessageSource for ChannelSource {
    fn next_message(&mut self) -> Option<Result<Message, ProtocolError>> {
        self.rx.recv().ok().map(Ok)
    }
}
