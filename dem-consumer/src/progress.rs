//! A progress line per material set on stderr: the replay's own output
//! records (crack counts, equilibrium reports) drive it, so the replay does
//! not know it exists. A static-engine replay with friction can run for an
//! hour; without this the terminal showed nothing until the end.
//!
//! Also the lines that end a run on the terminal ([`look_at_it`]): a
//! newcomer who has just run the main job learns from them which file was
//! written and the command that shows it.

use std::path::{Path, PathBuf};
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
    #[cfg(test)]
    fn state(&self) -> (u64, String) {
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

    fn checkpoint(&mut self) -> Result<(), ProtocolError> {
        self.inner.checkpoint()
    }

    fn finish(&mut self) -> Result<(), ProtocolError> {
        self.bar.finish_and_clear();
        self.inner.finish()
    }
}

/// Where the layout lives in the repository.
pub const FOXGLOVE_LAYOUT: &str = "foxglove/pnm-dem.layout.json";

/// The `pnm-inspect` to suggest and the Foxglove layout, as the user's shell
/// can name them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Viewers {
    /// `pnm-inspect` next to this executable (cargo builds every binary of
    /// the workspace into one directory), or plain `pnm-inspect` (PATH).
    pub inspect: String,
    /// The repository's layout, found above this executable (it sits in
    /// `<repo>/target/<profile>/`); `None` for an installed binary.
    pub layout: Option<String>,
}

impl Viewers {
    /// Looks next to and above the running executable; paths below the
    /// current directory are shown relative to it, as a user types them.
    pub fn find() -> Self {
        let exe = std::env::current_exe().ok();
        let cwd = std::env::current_dir().ok();
        let shown = |p: &Path| match cwd.as_deref().and_then(|d| p.strip_prefix(d).ok()) {
            Some(rel) => format!("./{}", rel.display()),
            None => p.display().to_string(),
        };
        let inspect = exe
            .as_deref()
            .map(|e| e.with_file_name(format!("pnm-inspect{}", std::env::consts::EXE_SUFFIX)))
            .filter(|p| p.is_file())
            .map_or_else(|| "pnm-inspect".to_string(), |p| shown(&p));
        let layout = exe.as_deref().and_then(|e| {
            e.ancestors()
                .map(|d| d.join(FOXGLOVE_LAYOUT))
                .find(|p| p.is_file())
                .map(|p| shown(&p))
        });
        Self { inspect, layout }
    }
}

/// The closing lines of a run: which command turns the first file output
/// into PNG figures and which opens it in Foxglove. `None` when no output
/// is a file (`--out -` streams to stdout; the user chose where it goes).
pub fn look_at_it(targets: &[String], viewers: &Viewers) -> Option<String> {
    let first = targets.iter().find(|t| t.as_str() != "-")?;
    let out = Path::new(first);
    let stem = out.file_stem()?.to_string_lossy().into_owned();
    let sibling = |suffix: &str| -> String {
        let name: PathBuf = out.with_file_name(format!("{stem}{suffix}"));
        shell_word(&name.display().to_string())
    };
    let inspect = shell_word(&viewers.inspect);
    let (out_word, scene) = (shell_word(first), sibling("-scene.mcap"));
    let mut text = String::new();
    if targets.len() > 1 {
        text += &format!("{} outputs; for each, as for the first:\n", targets.len());
    }
    text += &format!(
        "figures:  {inspect} plot {out_word} --out {}\n",
        sibling("-figures")
    );
    let layout = viewers.layout.as_deref().unwrap_or(FOXGLOVE_LAYOUT);
    text += &format!(
        "Foxglove: {inspect} scene {out_word} {scene}, then open {scene} with the layout {}\n",
        shell_word(layout)
    );
    Some(text)
}

/// `word` as one shell word: unchanged when it has nothing a POSIX shell
/// would split or expand, else single-quoted.
fn shell_word(word: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "/._-+=,:@%".contains(c);
    if !word.is_empty() && word.chars().all(plain) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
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

    fn viewers() -> Viewers {
        Viewers {
            inspect: "./target/release/pnm-inspect".into(),
            layout: Some("./foxglove/pnm-dem.layout.json".into()),
        }
    }

    /// The main job (`--out run.mcap`) ends with the figure command and the
    /// Foxglove steps for that very file, each runnable as printed.
    #[test]
    fn the_closing_lines_name_the_output_and_how_to_look_at_it() {
        let text = look_at_it(&["run.mcap".into()], &viewers()).unwrap();
        assert_eq!(
            text,
            "figures:  ./target/release/pnm-inspect plot run.mcap --out run-figures\n\
             Foxglove: ./target/release/pnm-inspect scene run.mcap run-scene.mcap, \
             then open run-scene.mcap with the layout ./foxglove/pnm-dem.layout.json\n"
        );
    }

    /// Several outputs: the commands are for the first file, next to it;
    /// a name the shell would split is quoted.
    #[test]
    fn several_outputs_and_awkward_names() {
        let targets = vec!["out dir/it's.mcap".to_string(), "out dir/b.mcap".into()];
        let text = look_at_it(&targets, &viewers()).unwrap();
        assert!(
            text.starts_with("2 outputs; for each, as for the first:\n"),
            "{text}"
        );
        assert!(
            text.contains("plot 'out dir/it'\\''s.mcap' --out 'out dir/it'\\''s-figures'\n"),
            "{text}"
        );
        assert!(text.contains("scene 'out dir/it'\\''s.mcap' 'out dir/it'\\''s-scene.mcap'"));
    }

    /// Streaming to stdout: no file to point at, so nothing to say.
    #[test]
    fn nothing_for_a_stream() {
        assert_eq!(look_at_it(&["-".into()], &viewers()), None);
    }

    /// Without the repository around the executable the layout is named by
    /// its place in the repository, and `pnm-inspect` by its name.
    #[test]
    fn an_installed_binary_names_the_layout_in_the_repository() {
        let v = Viewers {
            inspect: "pnm-inspect".into(),
            layout: None,
        };
        let text = look_at_it(&["r.mcap".into()], &v).unwrap();
        assert!(text.contains("figures:  pnm-inspect plot r.mcap --out r-figures\n"));
        assert!(text.ends_with("with the layout foxglove/pnm-dem.layout.json\n"));
    }
}
