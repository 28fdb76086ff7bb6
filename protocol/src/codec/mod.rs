//! Message bodies to bytes and back. One function pair per codec
//! ([`json`], [`bincode`]); [`encode`]/[`decode`] pick the codec a topic
//! travels with ([`Message::codec`]). Transports call only these functions,
//! so a codec can be swapped in one place.
//!
//! The functions here have no recording around them: their errors carry
//! the path `<bytes>` and sequence 0, and transports restate them with the
//! real source name and message index.

pub mod bincode;
pub mod json;

use crate::message::Codec;
use crate::{Message, ProtocolError};

/// Path placed in errors of the bare codec functions.
pub(crate) const NO_PATH: &str = "<bytes>";

/// Encodes `msg` with the codec of its topic.
pub fn encode(msg: &Message) -> Result<Vec<u8>, ProtocolError> {
    match msg.codec() {
        Codec::Json => json::encode(msg),
        Codec::Bincode => bincode::encode(msg),
    }
}

/// Decodes a message body received on `topic` with that topic's codec.
pub fn decode(topic: &str, bytes: &[u8]) -> Result<Message, ProtocolError> {
    match Codec::of_topic(topic) {
        Some(Codec::Json) => json::decode(topic, bytes),
        Some(Codec::Bincode) => bincode::decode(topic, bytes),
        None => Err(unknown_topic(topic)),
    }
}

pub(crate) fn decode_error(topic: &str, reason: impl std::fmt::Display) -> ProtocolError {
    ProtocolError::Decode {
        path: NO_PATH.into(),
        topic: topic.into(),
        sequence: 0,
        reason: reason.to_string(),
    }
}

pub(crate) fn encode_error(topic: &str, reason: impl std::fmt::Display) -> ProtocolError {
    ProtocolError::Encode {
        path: NO_PATH.into(),
        topic: topic.into(),
        reason: reason.to_string(),
    }
}

fn unknown_topic(topic: &str) -> ProtocolError {
    decode_error(topic, "no message type is known for this topic")
}

/// Refuses a header written by a protocol major this build does not read.
/// Checked on the version field alone, before the rest of the header is
/// decoded: a future major may have changed the other fields.
pub(crate) fn check_major(found: u16) -> Result<(), ProtocolError> {
    let supported = crate::PROTOCOL_VERSION.major;
    if found == supported {
        Ok(())
    } else {
        Err(ProtocolError::UnsupportedVersion {
            path: NO_PATH.into(),
            found,
            supported,
        })
    }
}

macro_rules! decode_arms {
    (($topic:expr, $decode:ident, $bytes:expr)
     $($variant:ident($ty:ty) $konst:ident = $name:literal, $codec:ident, $file:literal;)*) => {
        match $topic {
            $(crate::topics::$konst => $decode($topic, $bytes).map(crate::Message::$variant),)*
            other => Err(crate::codec::decode_error(
                other,
                "no message type is known for this topic",
            )),
        }
    };
}
pub(crate) use decode_arms;

/// Builds the [`Message`] variant of `topic` from a decoder of its body type
/// (the registry in [`crate::topics`]).
macro_rules! decode_by_topic {
    ($topic:expr, $decode:ident, $bytes:expr) => {
        crate::topics::for_each_topic!(decode_arms, ($topic, $decode, $bytes))
    };
}
pub(crate) use decode_by_topic;

macro_rules! body_arms {
    (($msg:expr, $body:ident, $e:expr)
     $($variant:ident($ty:ty) $konst:ident = $name:literal, $codec:ident, $file:literal;)*) => {
        match $msg {
            $(crate::Message::$variant($body) => $e,)*
        }
    };
}
pub(crate) use body_arms;

/// Applies `$e` to the body of any [`Message`] (every body is `Serialize`).
macro_rules! with_body {
    ($msg:expr, $body:ident => $e:expr) => {
        crate::topics::for_each_topic!(body_arms, ($msg, $body, $e))
    };
}
pub(crate) use with_body;
