//! Mapping of drying time \[s\] to MCAP log time \[ns\].
//!
//! MCAP log times are u64 nanoseconds. Drying time maps one to one
//! (`round(time_s · 1e9)`), so Foxglove's time axis reads seconds of drying.
//! Times below 0.5 ns round to 0 and times beyond ~584 years saturate at
//! `u64::MAX`; negative or NaN times map to 0. The exact time is always in
//! the message body (`time_s`), the log time is only for tools.

pub fn log_time_ns(time_s: f64) -> u64 {
    if time_s.is_nan() || time_s <= 0.0 {
        return 0;
    }
    let ns = (time_s * 1e9).round();
    if ns >= u64::MAX as f64 {
        u64::MAX
    } else {
        ns as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_seconds_to_nanoseconds_and_saturates() {
        assert_eq!(log_time_ns(1.5), 1_500_000_000);
        assert_eq!(log_time_ns(2e-10), 0);
        assert_eq!(log_time_ns(-1.0), 0);
        assert_eq!(log_time_ns(f64::NAN), 0);
        assert_eq!(log_time_ns(1e30), u64::MAX);
        assert!(log_time_ns(3.0e-9) == 3);
    }
}
