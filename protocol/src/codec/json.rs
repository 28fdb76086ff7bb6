//! JSON (serde_json) bodies: the codec of the small topics, readable by any
//! MCAP tool against the JSON Schemas in `schemas/`.
//!
//! JSON has no NaN or infinity; serde_json would silently write `null`,
//! which then fails to decode (and to validate). So encoding refuses
//! non-finite numbers and names the field, instead of leaving a recording
//! that cannot be read back.

use serde::de::DeserializeOwned;
use serde_json::Value;

use super::{
    body_arms, check_major, decode_arms, decode_by_topic, decode_error, encode_error, with_body,
};
use crate::{Message, ProtocolError, topics};

pub fn encode(msg: &Message) -> Result<Vec<u8>, ProtocolError> {
    let topic = msg.topic();
    let value =
        with_body!(msg, body => serde_json::to_value(body)).map_err(|e| encode_error(topic, e))?;
    // No message type has optional fields, so every `null` is a NaN or
    // infinity that serde_json mapped to null.
    if let Some(path) = first_null(&value, String::new()) {
        return Err(encode_error(
            topic,
            format!("field {path} is NaN or infinite, which JSON cannot represent"),
        ));
    }
    serde_json::to_vec(&value).map_err(|e| encode_error(topic, e))
}

pub fn decode(topic: &str, bytes: &[u8]) -> Result<Message, ProtocolError> {
    if topic == topics::HEADER {
        check_header_version(bytes)?;
    }
    let decoded = decode_by_topic!(topic, body_of, bytes);
    // Only a report that does not read as 1.1 is parsed a second time.
    if decoded.is_err()
        && topic == topics::EQUILIBRIUM
        && let Some(upgraded) = equilibrium_from_1_0(bytes)
    {
        return decode_by_topic!(topic, body_of, &upgraded);
    }
    decoded
}

/// A protocol 1.0 equilibrium report had a top-level `unbalanced_ratio`
/// for both engines (1.1 nests each engine's own measure in `balance`).
/// Such a report reads as a dynamic engine's ratio — the only meaning 1.0
/// could state — so that older recordings stay readable.
fn equilibrium_from_1_0(bytes: &[u8]) -> Option<Vec<u8>> {
    let mut value: Value = serde_json::from_slice(bytes).ok()?;
    let map = value.as_object_mut()?;
    if map.contains_key("balance") {
        return None;
    }
    let ratio = map.remove("unbalanced_ratio")?;
    map.insert(
        "balance".into(),
        serde_json::json!({ "unbalanced_ratio": ratio }),
    );
    serde_json::to_vec(&value).ok()
}

fn body_of<T: DeserializeOwned>(topic: &str, bytes: &[u8]) -> Result<T, ProtocolError> {
    serde_json::from_slice(bytes).map_err(|e| decode_error(topic, e))
}

/// Reads only `protocol.major` of a header, so a header of another major
/// is refused as such even if its other fields no longer parse.
fn check_header_version(bytes: &[u8]) -> Result<(), ProtocolError> {
    #[derive(serde::Deserialize)]
    struct Major {
        major: u16,
    }
    #[derive(serde::Deserialize)]
    struct VersionOnly {
        protocol: Major,
    }
    match serde_json::from_slice::<VersionOnly>(bytes) {
        Ok(v) => check_major(v.protocol.major),
        // Not even the version is readable: the full decode reports why.
        Err(_) => Ok(()),
    }
}

fn first_null(value: &Value, path: String) -> Option<String> {
    match value {
        Value::Null => Some(if path.is_empty() { "/".into() } else { path }),
        Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, v)| first_null(v, format!("{path}/{i}"))),
        Value::Object(map) => map
            .iter()
            .find_map(|(k, v)| first_null(v, format!("{path}/{k}"))),
        _ => None,
    }
}
