//! `pnm-inspect`: look at a recording without a viewer (info, PNG figures),
//! or prepare it for one (ParaView time series, Foxglove scene).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use inspect::scene::SceneOptions;
use inspect::{InspectError, Recording};
use protocol::output::End;

#[derive(Parser)]
#[command(
    name = "pnm-inspect",
    version,
    about = "Inspect pnm-producer / dem-consumer recordings (MCAP)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Topics, message counts, drying-time range, header, drying end and run summary.
    Info {
        recording: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// PNG figures: drying curve, saturation vs time, cracks vs saturation, x–z slices.
    Plot {
        recording: PathBuf,
        /// Directory for the PNG files (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Network saturations of the slices, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "0.9,0.6,0.3")]
        at: Vec<f64>,
        /// Another recording of the same run to take missing records from
        /// (e.g. the producer's file next to the consumer's output).
        #[arg(long)]
        also: Vec<PathBuf>,
    },
    /// ParaView time series: DIR/run.pvd plus .vtp files per frame.
    ExportVtk {
        recording: PathBuf,
        dir: PathBuf,
        /// Export every N-th frame (and the last).
        #[arg(long, default_value_t = 1)]
        every: usize,
        #[arg(long)]
        also: Vec<PathBuf>,
    },
    /// Copy a recording and add a /viz/scene topic (foxglove.SceneUpdate).
    Scene {
        input: PathBuf,
        output: PathBuf,
        /// One scene update every N frames (and the last).
        #[arg(long, default_value_t = 10)]
        every: usize,
        /// Metres per scene unit (default: one lattice spacing).
        #[arg(long)]
        unit_m: Option<f64>,
        #[arg(long)]
        also: Vec<PathBuf>,
    },
}

/// Exit status: 0 done (`info` of a partial recording included: it prints
/// what the file holds and warns), 2 bad input (refused before any output is
/// written), 1 an output could not be written (stdout included).
fn main() -> ExitCode {
    let cli = parse_args();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            protocol::stdio::report("pnm-inspect", &e);
            ExitCode::from(e.exit_status())
        }
    }
}

fn print(text: &str) -> Result<(), InspectError> {
    protocol::stdio::print(text).map_err(InspectError::writing)
}

fn eprint(text: &str) -> Result<(), InspectError> {
    protocol::stdio::eprint(text).map_err(InspectError::writing)
}

/// Names of the files `plot` writes into its directory.
fn is_figure(name: &str) -> bool {
    name.ends_with(".png")
}

/// Names of the files `export-vtk` writes into its directory.
fn is_vtk(name: &str) -> bool {
    name.ends_with(".vtp") || name == "run.pvd"
}

/// Refuses an input that sits in `dir` under a name the command writes.
fn refuse_inputs_in(
    inputs: &[PathBuf],
    dir: &Path,
    writes: fn(&str) -> bool,
) -> Result<(), InspectError> {
    let ends: Vec<End> = inputs.iter().map(|p| End::Path(p)).collect();
    protocol::output::refuse_inputs_in_output_dir(&ends, dir, writes)?;
    Ok(())
}

fn run(command: Command) -> Result<(), InspectError> {
    match command {
        Command::Info { recording, json } => {
            let info = inspect::info::info(&recording)?;
            print(&if json { info.to_json() } else { info.to_text() })?;
            if info.partial.is_some() {
                // Exit 0: what the file holds has been printed; the warning
                // (and `partial` in the output) says it is incomplete.
                eprint(&format!(
                    "pnm-inspect: warning: {} is a partial recording (the writer did not \
                     finish it); the information above is of its {} complete messages\n",
                    recording.display(),
                    info.messages
                ))?;
            }
        }
        Command::Plot {
            recording,
            out,
            at,
            also,
        } => {
            if let Some(bad) = at.iter().find(|s| !(0.0..=1.0).contains(*s)) {
                return Err(InspectError::Usage(format!(
                    "--at {bad}: a network saturation is between 0 and 1"
                )));
            }
            let inputs = with(recording, also);
            refuse_inputs_in(&inputs, &out, is_figure)?;
            let rec = Recording::open_all(&inputs)?;
            let report = inspect::figures::write_figures(&rec, &out, &at)?;
            for p in &report.written {
                print(&format!("wrote {}\n", p.display()))?;
            }
            for s in &report.skipped {
                eprint(&format!("skipped {s}\n"))?;
            }
        }
        Command::ExportVtk {
            recording,
            dir,
            every,
            also,
        } => {
            let inputs = with(recording, also);
            refuse_inputs_in(&inputs, &dir, is_vtk)?;
            let rec = Recording::open_all(&inputs)?;
            let r = inspect::paraview::export(&rec, &dir, every.max(1))?;
            print(&format!(
                "wrote {} ({} frames, {} files)\n",
                r.pvd.display(),
                r.frames,
                r.files
            ))?;
        }
        Command::Scene {
            input,
            output,
            every,
            unit_m,
            also,
        } => {
            let opts = SceneOptions {
                every: every.max(1),
                metres_per_unit: unit_m,
            };
            let r = inspect::scene::write_scene_copy(&input, &also, &output, &opts)?;
            print(&format!(
                "wrote {}: {} messages copied, {} scene updates on {}{}\n",
                r.output.display(),
                r.copied,
                r.updates,
                inspect::scene::SCENE_TOPIC,
                if r.replaced > 0 {
                    format!(" (replacing {} earlier ones)", r.replaced)
                } else {
                    String::new()
                }
            ))?;
        }
    }
    Ok(())
}

fn with(first: PathBuf, mut also: Vec<PathBuf>) -> Vec<PathBuf> {
    also.insert(0, first);
    also
}

/// The command line, or the exit after help, version or a usage error
/// printed by the parser.
fn parse_args() -> Cli {
    Cli::try_parse()
        .unwrap_or_else(|e| protocol::stdio::exit_after_parser_output(e.print(), e.exit_code()))
}
