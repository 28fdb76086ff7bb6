//! bincode 2 bodies (serde, `config::standard()`): the codec of the bulk
//! topics. The layout is documented in the schema record of each bulk
//! topic (see [`crate::schema::BINCODE_LAYOUT`]).

use ::bincode::config::standard;
use serde::de::DeserializeOwned;

use super::{
    body_arms, check_major, decode_arms, decode_by_topic, decode_error, encode_error, with_body,
};
use crate::{Message, ProtocolError, ProtocolVersion, topics};

pub fn encode(msg: &Message) -> Result<Vec<u8>, ProtocolError> {
    with_body!(msg, body => ::bincode::serde::encode_to_vec(body, standard()))
        .map_err(|e| encode_error(msg.topic(), e))
}

pub fn decode(topic: &str, bytes: &[u8]) -> Result<Message, ProtocolError> {
    if topic == topics::HEADER {
        // `protocol` is the header's first field, so it can be read from the
        // prefix alone, before the rest (which another major may have changed).
        if let Ok((v, _)) =
            ::bincode::serde::decode_from_slice::<ProtocolVersion, _>(bytes, standard())
        {
            check_major(v.major)?;
        }
    }
    decode_by_topic!(topic, body_of, bytes)
}

fn body_of<T: DeserializeOwned>(topic: &str, bytes: &[u8]) -> Result<T, ProtocolError> {
    let (value, used) = ::bincode::serde::decode_from_slice(bytes, standard())
        .map_err(|e| decode_error(topic, e))?;
    if used != bytes.len() {
        return Err(decode_error(
            topic,
            format!("{} trailing bytes after the message", bytes.len() - used),
        ));
    }
    Ok(value)
}
