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
    /// not know. Bulk topics (one value per particle, bond or throat) use
    /// bincode, everything else JSON.
    pub fn of_topic(topic: &str) -> Option<Codec> {
        match topic {
            topics::FORCES | topics::CONTACT_FORCES | topics::THROAT_GEOMETRY | topics::THROATS => {
                Some(Codec::Bincode)
            }
            topics::HEADER
            | topics::STATS
            | topics::DRYING_END
            | topics::BOND_BREAKS
            | topics::EQUILIBRIUM
            | topics::CRACK_COUNTS
            | topics::SUMMARY => Some(Codec::Json),
            _ => None,
        }
    }

    /// MCAP message encoding of a channel carrying this codec.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Codec::Json => "json",
            Codec::Bincode => crate::schema::BINCODE_MESSAGE_ENCODING,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    Header(RecordingHeader),
    Forces(ForceFrame),
    Stats(DryingStats),
    DryingEnd(DryingEnd),
    BondBreak(BondBreak),
    Equilibrium(EquilibriumReport),
    ContactForces(ContactForceSnapshot),
    CrackCounts(FrameCrackCounts),
    Summary(RunSummary),
    ThroatGeometry(ThroatGeometry),
    Throats(ThroatSaturations),
}

impl Message {
    pub fn topic(&self) -> &'static str {
        match self {
            Message::Header(_) => topics::HEADER,
            Message::Forces(_) => topics::FORCES,
            Message::Stats(_) => topics::STATS,
            Message::DryingEnd(_) => topics::DRYING_END,
            Message::BondBreak(_) => topics::BOND_BREAKS,
            Message::Equilibrium(_) => topics::EQUILIBRIUM,
            Message::ContactForces(_) => topics::CONTACT_FORCES,
            Message::CrackCounts(_) => topics::CRACK_COUNTS,
            Message::Summary(_) => topics::SUMMARY,
            Message::ThroatGeometry(_) => topics::THROAT_GEOMETRY,
            Message::Throats(_) => topics::THROATS,
        }
    }

    /// How this message is encoded on the wire.
    pub fn codec(&self) -> Codec {
        match self {
            Message::Forces(_)
            | Message::ContactForces(_)
            | Message::ThroatGeometry(_)
            | Message::Throats(_) => Codec::Bincode,
            Message::Header(_)
            | Message::Stats(_)
            | Message::DryingEnd(_)
            | Message::BondBreak(_)
            | Message::Equilibrium(_)
            | Message::CrackCounts(_)
            | Message::Summary(_) => Codec::Json,
        }
    }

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
