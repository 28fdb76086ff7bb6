//! `pnm-producer`: dries a pore network and writes capillary-force frames
//! (MCAP file or live stream). Thin: parsing, progress and exit codes; the
//! library does the work.
//!
//! Exit status: 0 done; 2 bad input (scene, `--set`, radii file, an output
//! that is an input or cannot be created), refused before any output is
//! touched; 1 a failure during the run (a write error, the physics);
//! 130/143 interrupted (also while an output FIFO waits for its reader).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pnm_producer::scene::DEFAULT_SCENE_TOML;
use pnm_producer::{Error, Observer, Progress, Scene};
use protocol::DryingPeriod;
use protocol::output::End;

#[derive(Debug, Parser)]
#[command(
    name = "pnm-producer",
    version,
    about = "Pore network drying (isothermal; nonviscous, immobile or viscous liquid) writing capillary-force frames"
)]
struct Cli {
    /// Scene file (TOML); the built-in default scene when absent.
    #[arg(long, value_name = "PATH")]
    scene: Option<PathBuf>,
    /// Output: an MCAP file, or `-` for a live MCAP stream on stdout.
    #[arg(long, value_name = "PATH|-", required_unless_present_any = ["print_default_scene", "print_scene"])]
    out: Option<String>,
    /// Override a scene key, e.g. `--set liquid.regime=immobile` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Shorthand for `--set network.seed=N`.
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// How an output file is cut into chunks, the part a killed run's file
    /// keeps: `frame` (one per frame, and per 1 MiB within a frame) or a
    /// size such as `4MiB` (better compression of small frames; a kill
    /// loses up to that much). A stream sends every message at once either way.
    #[arg(long, value_name = "frame|SIZE", default_value = "frame", value_parser = protocol::transport::Chunking::parse)]
    chunks: protocol::transport::Chunking,
    /// No progress bar and no summary.
    #[arg(long, short)]
    quiet: bool,
    /// Print the complete commented default scene and exit.
    #[arg(long)]
    print_default_scene: bool,
    /// Print the effective scene (after --scene, --set, --seed) and exit.
    #[arg(long)]
    print_scene: bool,
}

/// Progress bar (only on a terminal) and interruption polling.
struct Terminal {
    bar: Option<ProgressBar>,
    started: Instant,
    last_draw: Instant,
    first_period_end: Option<(f64, f64)>,
}

impl Observer for Terminal {
    fn progress(&mut self, p: &Progress) {
        if self.first_period_end.is_none() && p.period == DryingPeriod::Second {
            self.first_period_end = Some((p.saturation, p.time_s));
        }
        if let Some(bar) = &self.bar
            && self.last_draw.elapsed() >= Duration::from_millis(100)
        {
            self.last_draw = Instant::now();
            let rate = p.events as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
            bar.set_position(((1.0 - p.saturation) * 1000.0).round() as u64);
            bar.set_message(format!(
                "S = {:.3}  {} events ({:.0}/s)  {} solves",
                p.saturation, p.events, rate, p.vapour_solves
            ));
        }
    }

    fn stop_requested(&mut self) -> bool {
        protocol::interrupt::requested()
    }
}

/// Bad input (before anything is written).
const EXIT_BAD_INPUT: u8 = 2;
/// A failure while running.
const EXIT_FAILED: u8 = 1;

fn main() -> ExitCode {
    let cli = parse_args();
    match real_main(&cli) {
        Ok(code) => code,
        Err((code, e)) => {
            protocol::stdio::report("pnm-producer: error", &e);
            ExitCode::from(code)
        }
    }
}

/// Failures come with their exit status.
fn real_main(cli: &Cli) -> Result<ExitCode, (u8, Error)> {
    let bad_input = |e: Error| (EXIT_BAD_INPUT, e);
    let failed = |e: Error| {
        let code = if e.is_bad_input() {
            EXIT_BAD_INPUT
        } else {
            EXIT_FAILED
        };
        (code, e)
    };
    if cli.print_default_scene {
        protocol::stdio::print(DEFAULT_SCENE_TOML).map_err(|e| failed(e.into()))?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut overrides = cli.set.clone();
    if let Some(seed) = cli.seed {
        overrides.push(format!("network.seed={seed}"));
    }
    let scene = Scene::load(cli.scene.as_deref(), &overrides).map_err(bad_input)?;
    if cli.print_scene {
        protocol::stdio::print(&scene.to_toml()).map_err(|e| failed(e.into()))?;
        return Ok(ExitCode::SUCCESS);
    }
    scene.check_memory().map_err(bad_input)?;
    let out = cli.out.as_deref().unwrap_or("-");
    let mut inputs: Vec<End> = cli.scene.iter().map(|p| End::Path(p)).collect();
    inputs.extend(
        scene
            .network
            .radii_file
            .iter()
            .map(|p| End::Path(Path::new(p))),
    );
    protocol::output::refuse_inputs_as_outputs(&inputs, &[End::output(out)])
        .map_err(|e| bad_input(e.into()))?;
    protocol::interrupt::install().map_err(|e| failed(e.into()))?;
    let mut sink = protocol::transport::open_sink_with(out, cli.chunks).map_err(|e| {
        // A signal while a FIFO waits for its reader is an interruption.
        if protocol::interrupt::requested() {
            (interrupted_code(), e.into())
        } else {
            bad_input(e.into())
        }
    })?;
    let bar = (!cli.quiet && std::io::stderr().is_terminal()).then(|| {
        let bar = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("drying [{bar:30}] {msg}  ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar
    });
    let mut term = Terminal {
        bar,
        started: Instant::now(),
        last_draw: Instant::now() - Duration::from_secs(1),
        first_period_end: None,
    };
    let result = pnm_producer::run(&scene, sink.as_mut(), &mut term);
    if let Some(bar) = &term.bar {
        bar.finish_and_clear();
    }
    let end = result.map_err(failed)?;
    if !cli.quiet {
        let [px, py, pz] = scene.lattice.particles;
        let first = match term.first_period_end {
            Some((s, t)) => format!(
                "the first drying period (normalised rate ≥ {}) ended at saturation {s:.3} after {t:.4e} s",
                protocol::FIRST_PERIOD_MIN_NORMALISED_RATE
            ),
            None => "the rate never fell below the first-period threshold".into(),
        };
        let effects: Vec<String> = end
            .effects
            .iter()
            .map(|e| {
                if e.enabled {
                    format!("{} {} ({:.3} s)", e.name, e.work, e.time_s)
                } else {
                    format!("{} off", e.name)
                }
            })
            .collect();
        protocol::stdio::eprint(&format!(
            "pnm-producer: {status} — {px}×{py}×{pz} particles, {regime} liquid: {events} events over \
             {time:.4e} s of drying (final saturation {sat:.3e}); {first}; {solves} vapour solves; \
             {frames} frames written to {out}; wall time {wall:.3} s; work: {effects}.\n",
            status = end.status,
            regime = scene.liquid.regime,
            events = end.events,
            time = end.time_s,
            sat = end.final_saturation,
            solves = end.vapour_solves,
            frames = end.frames,
            out = if out == "-" { "stdout" } else { out },
            wall = end.wall_time_s,
            effects = effects.join(", "),
        ))
        .map_err(|e| failed(e.into()))?;
    }
    if end.status == protocol::DryingStatus::Interrupted {
        return Ok(ExitCode::from(interrupted_code()));
    }
    Ok(ExitCode::SUCCESS)
}

fn interrupted_code() -> u8 {
    u8::try_from(protocol::interrupt::exit_code()).unwrap_or(EXIT_FAILED)
}

/// The command line, or the exit after help, version or a usage error
/// printed by the parser.
fn parse_args() -> Cli {
    Cli::try_parse()
        .unwrap_or_else(|e| protocol::stdio::exit_after_parser_output(e.print(), e.exit_code()))
}
