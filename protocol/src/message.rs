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
        }
    }

    pub fn log_time_ns(&self) -> u64 {
        log_time_ns(self.time_s())
    }
}
