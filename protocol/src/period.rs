//! The one rule that splits a drying run into its first and second period.
//!
//! First period: the surface is still wet enough that the boundary layer,
//! not the dry zone inside the body, limits evaporation, so the rate stays
//! near its initial value. Second period: a dry zone has formed under the
//! surface and the rate falls. Operationally the first period ends at the
//! first frame whose normalised rate (rate / rate of the saturated network)
//! drops below [`FIRST_PERIOD_MIN_NORMALISED_RATE`]; it never comes back.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Normalised drying rate below which the first drying period has ended.
pub const FIRST_PERIOD_MIN_NORMALISED_RATE: f64 = 0.5;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DryingPeriod {
    First,
    Second,
}

/// Applies the period rule frame by frame (the rule has memory: once the
/// second period has begun it lasts to the end).
#[derive(Debug, Clone, Default)]
pub struct PeriodTracker {
    second_started: bool,
}

impl PeriodTracker {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn classify(&mut self, normalised_rate: f64) -> DryingPeriod {
        // A NaN rate ends the first period: never silently keep "first"
        // on garbage.
        if normalised_rate.is_nan() || normalised_rate < FIRST_PERIOD_MIN_NORMALISED_RATE {
            self.second_started = true;
        }
        if self.second_started {
            DryingPeriod::Second
        } else {
            DryingPeriod::First
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_period_lasts_while_rate_is_high_and_never_returns() {
        let mut t = PeriodTracker::new();
        assert_eq!(t.classify(1.0), DryingPeriod::First);
        assert_eq!(t.classify(0.8), DryingPeriod::First);
        assert_eq!(
            t.classify(FIRST_PERIOD_MIN_NORMALISED_RATE),
            DryingPeriod::First
        );
        assert_eq!(t.classify(0.49), DryingPeriod::Second);
        // A later rise of the rate (e.g. a cluster reconnecting) does not reopen it.
        assert_eq!(t.classify(0.9), DryingPeriod::Second);
    }

    #[test]
    fn nan_rate_is_second_period() {
        let mut t = PeriodTracker::new();
        assert_eq!(t.classify(f64::NAN), DryingPeriod::Second);
    }
}
