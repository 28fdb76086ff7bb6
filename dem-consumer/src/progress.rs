//! A progress line per material set on stderr: the replay's own output
//! records (crack counts, equilibrium reports) drive it, so the replay does
//! not know it exists. A static-engine replay with friction can run for an
//! hour; without this the terminal showed nothing until the end.

use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use protocol::{Message, MessageSink, ProtocolError};

/// Bar length: drying progress `1 − S` in thousandths.
const STEPS: u64 = 1000;
/// Redraw at most this often (a 5×5×10 replay writes thousands of frames/s).
const REDRAW: Duration = Duration::from_millis(100);

/// Bars for `names` (one per material set) on stderr, or `None` when
/// stderr is not a terminal.
pub fn bars(names: &[String]) -> Option<Vec<ProgressBar>> {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template("{prefix} [{bar:24}] {msg}  {elapsed}, ETA {eta}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    Some(
        names
            .iter()
            .map(|n| {
                let bar = multi.add(ProgressBar::new(STEPS));
                bar.set_style(style.clone());
                bar.set_prefix(n.clone());
                bar
            })
            .collect(),
    )
}

/// Forwards every message to `inner` unchanged and shows the run's state on
/// `bar`: frame, saturation, cracks so far, unconverged frames.
pub struct ProgressSink {
    inner: Box<dyn MessageSink>,
    bar: ProgressBar,
    unconverged: u64,
    last_draw: Option<Instant>,
}

impl ProgressSink {
    pub fn new(inner: Box<dyn MessageSink>, bar: ProgressBar) -> Self {
        Self {
            inner,
            bar,
            unconverged: 0,
            last_draw: None,
        }
    }

    /// Position of the bar (thousandths of the drying) and its text.
    pub fn state(&self) -> (u64, String) {
        (self.bar.position(), self.bar.message())
    }
}

impl MessageSink for ProgressSink {
    fn write(&mut self, msg: &Message) -> Result<(), ProtocolError> {
        match msg {
            Message::Equilibrium(e) if !e.converged => self.unconverged += 1,
            Message::CrackCounts(c) => {
                let due = self.last_draw.is_none_or(|t| t.elapsed() >= REDRAW);
                if due && c.saturation.is_finite() {
                    self.last_draw = Some(Instant::now());
                    let done = (1.0 - c.saturation).clamp(0.0, 1.0);
                    self.bar.set_position((done * STEPS as f64).round() as u64);
                    self.bar.set_message(format!(
                        "frame {}  S = {:.3}  cracks {} normal + {} shear  {} unconverged",
                        c.frame_seq, c.saturation, c.normal, c.shear, self.unconverged
                    ));
                }
            }
            _ => {}
        }
        self.inner.write(msg)
    }

    fn finish(&mut self) -> Result<(), ProtocolError> {
        self.bar.finish_and_clear();
        self.inner.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{EquilibriumReport, FrameCrackCounts};
    use std::sync::{Arc, Mutex};

    struct Recorder(Arc<Mutex<Vec<Message>>>);
    impl MessageSink for Recorder {
        fn write(&mut self, msg: &Message) -> Result<(), ProtocolError> {
            self.0.lock().unwrap().push(msg.clone());
            Ok(())
        }
        fn finish(&mut self) -> Result<(), ProtocolError> {
            Ok(())
        }
    }

    /// The wrapper must not change the output: every message reaches the
    /// inner sink unchanged and in order, and the bar follows 1 − S.
    #[test]
    fn forwards_every_message_and_tracks_saturation() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let bar = ProgressBar::with_draw_target(Some(STEPS), ProgressDrawTarget::hidden());
        let mut sink = ProgressSink::new(Box::new(Recorder(seen.clone())), bar);
        let eq = Message::Equilibrium(EquilibriumReport {
            frame_seq: 3,
            time_s: 1.0,
            saturation: 0.25,
            steps: 7,
            balance: protocol::Balance::UnbalancedRatio(1e-3),
            converged: false,
            kinetic_energy_j: 0.0,
            max_displacement_m: 0.0,
            bonds_broken: 2,
        });
        let counts = Message::CrackCounts(FrameCrackCounts {
            frame_seq: 3,
            time_s: 1.0,
            saturation: 0.25,
            normal: 1,
            shear: 1,
            total: 2,
        });
        sink.write(&eq).unwrap();
        sink.write(&counts).unwrap();
        let (pos, msg) = sink.state();
        assert_eq!(pos, 750);
        assert!(
            msg.contains("frame 3") && msg.contains("1 unconverged"),
            "{msg}"
        );
        sink.finish().unwrap();
        assert_eq!(*seen.lock().unwrap(), vec![eq, counts]);
    }
}
