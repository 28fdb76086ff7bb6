//! `pnm-producer`: dries a pore network and writes capillary-force frames
//! (MCAP file or live stream). Thin: parsing, progress and exit codes; the
//! library does the work.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pnm_producer::scene::DEFAULT_SCENE_TOML;
use pnm_producer::{Error, Observer, Progress, Scene};
use protocol::DryingPeriod;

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

fn main() -> ExitCode {
    let cli = Cli::parse();
    if cli.print_default_scene {
        print!("{DEFAULT_SCENE_TOML}");
        return ExitCode::SUCCESS;
    }
    match real_main(&cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("pnm-producer: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn real_main(cli: &Cli) -> Result<ExitCode, Error> {
    let mut overrides = cli.set.clone();
    if let Some(seed) = cli.seed {
        overrides.push(format!("network.seed={seed}"));
    }
    let scene = Scene::load(cli.scene.as_deref(), &overrides)?;
    if cli.print_scene {
        print!("{}", scene.to_toml());
        return Ok(ExitCode::SUCCESS);
    }
    let out = cli.out.as_deref().unwrap_or("-");
    protocol::interrupt::install()?;
    let mut sink = protocol::transport::open_sink(out)?;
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
    let end = result?;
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
        eprintln!(
            "pnm-producer: {status} — {px}×{py}×{pz} particles, {regime} liquid: {events} events over \
             {time:.4e} s of drying (final saturation {sat:.3e}); {first}; {solves} vapour solves; \
             {frames} frames written to {out}; wall time {wall:.3} s; work: {effects}.",
            status = end.status,
            regime = scene.liquid.regime.name(),
            events = end.events,
            time = end.time_s,
            sat = end.final_saturation,
            solves = end.vapour_solves,
            frames = end.frames,
            out = if out == "-" { "stdout" } else { out },
            wall = end.wall_time_s,
            effects = effects.join(", "),
        );
    }
    if end.status == "interrupted" {
        return Ok(ExitCode::from(
            u8::try_from(protocol::interrupt::exit_code()).unwrap_or(1),
        ));
    }
    Ok(ExitCode::SUCCESS)
}
