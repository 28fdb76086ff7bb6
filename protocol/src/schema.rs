//! The schema record of every topic, and the generator of `schemas/`.
//!
//! Every channel of a recording carries a real schema so that a reader (ours
//! or any MCAP tool) can tell what the bytes are:
//!
//! - JSON topics: schema encoding `jsonschema`, data = the JSON Schema
//!   (draft 2020-12) of the message type, generated from the Rust type with
//!   schemars.
//! - bincode topics: schema encoding [`BINCODE_SCHEMA_ENCODING`]
//!   (`bincode2-jsonschema`), message encoding [`BINCODE_MESSAGE_ENCODING`]
//!   (`bincode2`). Data = the JSON Schema of the *logical* value (the same
//!   value serialised as JSON would validate against it), whose `$comment`
//!   states the byte layout ([`BINCODE_LAYOUT`]). A tool that does not know
//!   bincode sees an unknown encoding instead of misreading bytes as JSON;
//!   a person sees exactly which fields come in which order.
//!
//! The files in `schemas/` are embedded with `include_str!`, so the schema
//! record written is byte for byte the checked-in file; a test fails when the
//! files differ from what the Rust types generate (regenerate with
//! [`REGENERATE_COMMAND`]). Adding a topic: create an empty
//! `schemas/<file>.json` first (it must exist to compile), then regenerate.

use schemars::{JsonSchema, Schema, schema_for};

use crate::message::Codec;
use crate::messages::*;
use crate::topics;

/// MCAP message encoding of the bincode topics.
pub const BINCODE_MESSAGE_ENCODING: &str = "bincode2";
/// MCAP schema encoding of the bincode topics' schema records.
pub const BINCODE_SCHEMA_ENCODING: &str = "bincode2-jsonschema";
/// MCAP schema encoding of the JSON topics' schema records (well known).
pub const JSON_SCHEMA_ENCODING: &str = "jsonschema";
/// Prefix of every schema name, e.g. `pnm_dem.ForceFrame`.
pub const SCHEMA_NAMESPACE: &str = "pnm_dem";
/// How to bring `schemas/` up to date with the Rust types.
pub const REGENERATE_COMMAND: &str = "cargo run -p protocol --release --bin gen-schemas";

/// The byte layout of a bincode message body, stated once.
pub const BINCODE_LAYOUT: &str = "Bytes on the wire: bincode 2.0.1 in serde mode with \
bincode::config::standard(), one value per MCAP message, no framing and no trailing bytes. \
Little-endian. Unsigned integers (u16, u32, u64) as varints: a value below 251 is one byte; \
otherwise a tag byte 251, 252 or 253 followed by the value as u16, u32 or u64 little-endian. \
u8 as one byte. f64 as 8 bytes and f32 as 4 bytes IEEE-754 little-endian (NaN and infinities \
allowed). bool as one byte 0 or 1. \
Strings and variable-length arrays (no minItems = maxItems below) as a varint length followed \
by the elements; fixed-length arrays (minItems = maxItems = N) as N elements with no length. \
Objects as their fields in the order of `properties`, without names. Enums as a varint variant \
index (the order of `oneOf` / `enum` below, starting at 0) followed by the variant's fields.";

/// Schema record of one topic.
#[derive(Debug, Clone, Copy)]
pub struct TopicSchema {
    pub topic: &'static str,
    pub codec: Codec,
    /// Schema record name, e.g. `pnm_dem.ForceFrame`.
    pub name: &'static str,
    /// File name in `schemas/`.
    pub file: &'static str,
    /// The checked-in schema, embedded at build time.
    pub text: &'static str,
    generate: fn() -> Schema,
}

macro_rules! topic_schema {
    ($topic:expr, $codec:ident, $ty:ty, $file:literal) => {
        TopicSchema {
            topic: $topic,
            codec: Codec::$codec,
            name: concat!("pnm_dem.", stringify!($ty)),
            file: $file,
            text: include_str!(concat!("../../schemas/", $file)),
            generate: generator::<$ty>,
        }
    };
}

macro_rules! topic_schemas {
    ($($variant:ident($ty:ty) $konst:ident = $name:literal, $codec:ident, $file:literal;)*) => {
        /// Every topic this build reads and writes, in registry order.
        pub static TOPICS: [TopicSchema; topics::ALL.len()] =
            [$(topic_schema!(topics::$konst, $codec, $ty, $file)),*];
    };
}
topics::for_each_topic!(topic_schemas);

/// The schema record of `topic`, if this build knows the topic.
pub fn for_topic(topic: &str) -> Option<&'static TopicSchema> {
    TOPICS.iter().find(|t| t.topic == topic)
}

impl TopicSchema {
    /// MCAP schema encoding of this topic's schema record.
    pub fn encoding(&self) -> &'static str {
        match self.codec {
            Codec::Json => JSON_SCHEMA_ENCODING,
            Codec::Bincode => BINCODE_SCHEMA_ENCODING,
        }
    }

    /// MCAP message encoding of this topic's channel.
    pub fn message_encoding(&self) -> &'static str {
        self.codec.message_encoding()
    }

    /// The schema file as the Rust types define it now (pretty JSON, final
    /// newline). Equal to [`Self::text`] unless `schemas/` is stale.
    pub fn generate(&self) -> String {
        let mut schema = (self.generate)();
        let comment = match self.codec {
            Codec::Json => format!(
                "Body of MCAP topic {} (message encoding json, schema {}). \
                 Generated from the Rust type; regenerate with `{}`.",
                self.topic, self.name, REGENERATE_COMMAND
            ),
            Codec::Bincode => format!(
                "Logical value of MCAP topic {} (message encoding {}, schema {}, schema \
                 encoding {}). {} Generated from the Rust type; regenerate with `{}`.",
                self.topic,
                BINCODE_MESSAGE_ENCODING,
                self.name,
                BINCODE_SCHEMA_ENCODING,
                BINCODE_LAYOUT,
                REGENERATE_COMMAND
            ),
        };
        schema.insert("$comment".into(), comment.into());
        let mut text = serde_json::to_string_pretty(&schema).expect("a schema is plain JSON");
        text.push('\n');
        text
    }
}

fn generator<T: JsonSchema>() -> Schema {
    schema_for!(T)
}
