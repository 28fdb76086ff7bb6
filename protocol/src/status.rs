//! The closed sets of values the recordings carry as text: the liquid
//! regime of a drying and how a run ended. Typed here, spelled on the wire
//! exactly as before (JSON strings), so every recording written before
//! still reads.

use std::fmt;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The liquid regime of a drying (the producer's `liquid.regime`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum LiquidRegime {
    /// Capillary pumping: each cluster drains from its widest gas-touching
    /// throat.
    Nonviscous,
    /// No liquid flow: each meniscus throat drains by its own interface
    /// flux.
    Immobile,
    /// Poiseuille flow in each cluster (Eq. 2), menisci stationary or
    /// moving.
    Viscous,
}

impl LiquidRegime {
    pub const ALL: [LiquidRegime; 3] = [Self::Nonviscous, Self::Immobile, Self::Viscous];

    /// Its spelling in scenes and recordings.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Nonviscous => "nonviscous",
            Self::Immobile => "immobile",
            Self::Viscous => "viscous",
        }
    }
}

impl fmt::Display for LiquidRegime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How a replay ended (`RunSummary::status`). On the wire: `"complete"`, or
/// the reason it stopped (an interrupt's starts with `"interrupted"`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", from = "String")]
pub enum RunStatus {
    /// Every frame was replayed.
    Complete,
    /// Stopped by a signal; the reason says where.
    Interrupted(String),
    /// Stopped by an error; the reason names it.
    Failed(String),
}

impl RunStatus {
    const COMPLETE: &'static str = "complete";

    /// Its text on the wire.
    pub fn as_str(&self) -> &str {
        match self {
            Self::Complete => Self::COMPLETE,
            Self::Interrupted(s) | Self::Failed(s) => s,
        }
    }

    pub fn is_complete(&self) -> bool {
        *self == Self::Complete
    }
}

/// The wire text read back (a replay builds its status typed where it
/// stops; the text is all a recording carries).
impl From<String> for RunStatus {
    fn from(s: String) -> Self {
        if s == Self::COMPLETE {
            Self::Complete
        } else if s.starts_with("interrupted") {
            Self::Interrupted(s)
        } else {
            Self::Failed(s)
        }
    }
}

impl From<RunStatus> for String {
    fn from(s: RunStatus) -> String {
        s.as_str().to_string()
    }
}

/// How a drying ended (`DryingEnd::status`). On the wire: `"dry"`,
/// `"interrupted"`, or why it stopped.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", from = "String")]
pub enum DryingStatus {
    /// The network dried out.
    Dry,
    /// Stopped by a signal.
    Interrupted,
    /// Stopped early; the reason names why.
    Stopped(String),
}

impl DryingStatus {
    /// Its text on the wire.
    pub fn as_str(&self) -> &str {
        match self {
            Self::Dry => "dry",
            Self::Interrupted => "interrupted",
            Self::Stopped(s) => s,
        }
    }
}

impl From<String> for DryingStatus {
    fn from(s: String) -> Self {
        match s.as_str() {
            "dry" => Self::Dry,
            "interrupted" => Self::Interrupted,
            _ => Self::Stopped(s),
        }
    }
}

impl From<DryingStatus> for String {
    fn from(s: DryingStatus) -> String {
        s.as_str().to_string()
    }
}

macro_rules! text_like {
    ($t:ty) => {
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl From<&str> for $t {
            fn from(s: &str) -> Self {
                Self::from(s.to_string())
            }
        }

        impl PartialEq<&str> for $t {
            fn eq(&self, other: &&str) -> bool {
                self.as_str() == *other
            }
        }

        /// The schema of the text it travels as.
        impl JsonSchema for $t {
            fn inline_schema() -> bool {
                true
            }
            fn schema_name() -> std::borrow::Cow<'static, str> {
                String::schema_name()
            }
            fn json_schema(g: &mut schemars::SchemaGenerator) -> schemars::Schema {
                String::json_schema(g)
            }
        }
    };
}
text_like!(RunStatus);
text_like!(DryingStatus);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wire_spelling_round_trips() {
        for s in [
            "complete",
            "interrupted by signal during frame 3",
            "frame 2: bad",
        ] {
            let st = RunStatus::from(s.to_string());
            assert_eq!(serde_json::to_string(&st).unwrap(), format!("{s:?}"));
            assert_eq!(st.as_str(), s);
        }
        assert!(RunStatus::from("complete".to_string()).is_complete());
        assert!(matches!(
            RunStatus::from("interrupted by signal".to_string()),
            RunStatus::Interrupted(_)
        ));
        for s in ["dry", "interrupted", "stalled: no evaporation"] {
            let st = DryingStatus::from(s.to_string());
            assert_eq!(serde_json::to_string(&st).unwrap(), format!("{s:?}"));
        }
        for r in LiquidRegime::ALL {
            assert_eq!(
                serde_json::to_string(&r).unwrap(),
                format!("{:?}", r.as_str())
            );
        }
    }
}
