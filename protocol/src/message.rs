//! The sum of all message types, and which topic and codec each travels on.

use crate::messages::*;
use crate::time::log_time_ns;
use crate::topics;

/// How a topic's messages are encoded on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Codec {
    /// UTF-8 JSON, schema = JSON Schema in `schemas/`.
    Json,
    /// bincode 2 (serde, standard config), schema = text description.
    Bincode,
}

impl Codec {
    /// The codec `topic` travels with; `None` for a topic this build does
    /// not know.
    pub fn of_topic(topic: &str) -> Option<Codec> {
        macro_rules! codec_of {
            ($($variant:ident($ty:ty) $konst:ident = $name:literal, $codec:ident, $file:literal;)*) => {
                match topic {
                    $(topics::$konst => Some(Codec::$codec),)*
                    _ => None,
                }
            };
        }
        topics::for_each_topic!(codec_of)
    }

    /// MCAP message encoding of a channel carrying this codec.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Codec::Json => "json",
            Codec::Bincode => crate::schema::BINCODE_MESSAGE_ENCODING,
        }
    }
}

macro_rules! message_enum {
    ($($variant:ident($ty:ty) $konst:ident = $name:literal, $codec:ident, $file:literal;)*) => {
        /// One message of any topic (the registry in [`crate::topics`]).
        #[derive(Debug, Clone, PartialEq)]
        pub enum Message {
            $($variant($ty),)*
        }

        impl Message {
            pub fn topic(&self) -> &'static str {
                match self {
                    $(Message::$variant(_) => topics::$konst,)*
                }
            }

            /// How this message is encoded on the wire.
            pub fn codec(&self) -> Codec {
                match self {
                    $(Message::$variant(_) => Codec::$codec,)*
                }
            }
        }
    };
}
topics::for_each_topic!(message_enum);

impl Message {
    /// Drying time the message belongs to (0 for the header).
    pub fn time_s(&self) -> f64 {
        match self {
            Message::Header(_) => 0.0,
            Message::Forces(m) => m.time_s,
            Message::Stats(m) => m.time_s,
            Message::DryingEnd(m) => m.time_s,
            Message::BondBreak(m) => m.time_s,
            Message::Equilibrium(m) => m.time_s,
            Message::ContactForces(m) => m.time_s,
            Message::CrackCounts(m) => m.time_s,
            Message::Summary(_) => 0.0,
            Message::ThroatGeometry(_) => 0.0,
            Message::Throats(m) => m.time_s,
        }
    }

    pub fn log_time_ns(&self) -> u64 {
        log_time_ns(self.time_s())
    }
}
