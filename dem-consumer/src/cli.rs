//! Command line: read one recording once, replay it against every material
//! set in parallel, one output per set.
//!
//! Threads: one reader thread decodes the input and hands every message to
//! each replay through a bounded channel (back-pressure: the reader runs
//! at most a few messages ahead of the slowest replay). Each replay runs on
//! its own thread; `--threads N` is the total budget, each replay's kernel
//! gets `max(1, N / sets)` threads. Results do not depend on `N`.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, sync_channel};
use std::time::Duration;

use clap::Parser;
use protocol::output::End;
use protocol::stdio::eprint;
use protocol::{Message, MessageSink, RunSummary};

use crate::error::{DemError, InputError};
use crate::material::MaterialSource;
use crate::progress::{self, ProgressSink};
use crate::replay::{replay_with, source_items};
use crate::sweep::{Sweep, expand, file_name};

#[derive(Debug, Parser)]
#[command(
    name = "dem-consumer",
    version,
    about = "Relax recorded capillary-force frames on a bonded sphere packing and record every crack"
)]
pub struct Cli {
    /// Recording to replay: an MCAP file, or `-` for a live MCAP stream on stdin.
    #[arg(long, value_name = "PATH|-")]
    pub input: String,
    /// Material set (TOML); repeat for several.
    #[arg(long = "material", value_name = "M.toml", required = true)]
    pub materials: Vec<PathBuf>,
    /// Override a material key in every set: `dotted.key=value`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Replay once per value: `key=v1,v2,…`; several sweeps multiply.
    #[arg(long = "sweep", value_name = "KEY=V1,V2,…")]
    pub sweeps: Vec<String>,
    /// Output MCAP file (`-` = stdout) when there is one material set.
    #[arg(long, value_name = "PATH|-", conflicts_with = "out_dir")]
    pub out: Option<String>,
    /// Output directory: one `<set name>.mcap` per material set.
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Thread budget N (default: all cores). Each material set replays on
    /// its own thread with max(1, N / sets) kernel threads, so with more
    /// sets than N more than N threads compute. Results do not depend on N.
    #[arg(long)]
    pub threads: Option<usize>,
    /// How an output file is cut into chunks, the part a killed run's file
    /// keeps: `frame` (one per frame, and per 1 MiB within a frame) or a
    /// size such as `4MiB` (better compression of small frames; a kill
    /// loses up to that much). A stream sends every message at once either way.
    #[arg(long, value_name = "frame|SIZE", default_value = "frame", value_parser = protocol::transport::Chunking::parse)]
    pub chunks: protocol::transport::Chunking,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
    /// Write 0 for the wall-clock fields of the run summary, so that the
    /// same input gives a byte-identical output.
    #[arg(long)]
    pub no_timing: bool,
}

/// Messages in flight per replay.
const FANOUT_CAPACITY: usize = 16;

/// `--threads` may ask for at most this many threads per available core:
/// results do not depend on the count, and beyond the cores threads only
/// compete (100 000 of them took 35 s to spawn before the OS refused).
pub const MAX_THREADS_PER_CORE: usize = 8;

/// The `--threads` budget: all cores by default; 0 or more than
/// [`MAX_THREADS_PER_CORE`] × the cores is a usage error.
fn thread_budget(asked: Option<usize>) -> Result<usize, DemError> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let Some(n) = asked else { return Ok(cores) };
    let max = MAX_THREADS_PER_CORE * cores;
    if n == 0 || n > max {
        return Err(DemError::Usage(format!(
            "--threads {n}: allowed 1 to {max} ({MAX_THREADS_PER_CORE} per core, {cores} cores \
             available); results do not depend on the thread count"
        )));
    }
    Ok(n)
}

/// Run the command; returns the process exit code (0 = every set complete).
pub fn run(cli: Cli) -> Result<i32, DemError> {
    let mut bases = Vec::new();
    for p in &cli.materials {
        let mut m = MaterialSource::read(p)?;
        for s in &cli.sets {
            m.set(s)?;
        }
        bases.push(m);
    }
    let sweeps = cli
        .sweeps
        .iter()
        .map(|s| Sweep::parse(s))
        .collect::<Result<Vec<_>, _>>()?;
    let sets = expand(&bases, &sweeps)?;
    // Every value that does not depend on the recording: a bad one is a
    // set-up error, before any input or output is opened.
    for m in &sets {
        m.validate()?;
    }
    let targets: Vec<String> = match (&cli.out, &cli.out_dir) {
        (Some(out), None) => {
            if sets.len() != 1 {
                return Err(DemError::Usage(format!(
                    "--out takes one material set, there are {}; use --out-dir",
                    sets.len()
                )));
            }
            vec![out.clone()]
        }
        (None, Some(dir)) => sets
            .iter()
            .map(|m| dir.join(file_name(&m.name)).display().to_string())
            .collect(),
        _ => return Err(DemError::Usage("give --out PATH or --out-dir DIR".into())),
    };
    let mut inputs = vec![End::input(&cli.input)];
    inputs.extend(cli.materials.iter().map(|p| End::Path(p)));
    let outputs: Vec<End> = targets.iter().map(|t| End::output(t)).collect();
    protocol::output::refuse_inputs_as_outputs(&inputs, &outputs)?;
    let total_threads = thread_budget(cli.threads)?;
    let kernel_threads = (total_threads / sets.len()).max(1);
    protocol::interrupt::install()?;
    // The input first, then every output, before any work: a missing input
    // or a bad output path fails with nothing written (and an output file
    // appears under its name only once finished, see `McapSink`).
    let source = header_checked(protocol::transport::open_source(&cli.input)?, &sets)?;
    if let Some(dir) = &cli.out_dir {
        std::fs::create_dir_all(dir).map_err(|e| {
            DemError::Usage(format!("cannot create --out-dir {}: {e}", dir.display()))
        })?;
    }
    let mut sinks = Vec::new();
    for t in &targets {
        sinks.push(protocol::transport::open_sink_with(t, cli.chunks)?);
    }
    let names: Vec<String> = sets.iter().map(|m| m.name.clone()).collect();
    if let Some(bars) = (!cli.quiet).then(|| progress::bars(&names)).flatten() {
        sinks = sinks
            .into_iter()
            .zip(bars)
            .map(|(s, b)| Box::new(ProgressSink::new(s, b)) as Box<dyn MessageSink>)
            .collect();
    }
    // Also for one set: the reader thread may block in a read of a live
    // pipe while the replay still notices an interrupt.
    let summaries = fan_out(source, &sets, sinks, kernel_threads, !cli.no_timing);
    let mut code = 0;
    for (s, target) in summaries.iter().zip(&targets) {
        if !s.status.is_complete() {
            code = if protocol::interrupt::requested() {
                protocol::interrupt::exit_code()
            } else {
                1
            };
            if eprint(&format!("dem-consumer: {}: {}\n", s.material, s.status)).is_err() {
                code = code.max(1);
            }
        }
        if !cli.quiet {
            let line = format!(
                "{}: {} frames, {} DEM steps (Δt = {:.3e} s), cracks {} normal + {} shear = {} of {} bonds ({:.1} %), {:.2} s → {}\n",
                s.material,
                s.frames,
                s.dem_steps_total,
                s.time_step_s,
                s.cracks_normal,
                s.cracks_shear,
                s.cracks_normal + s.cracks_shear,
                s.bonds_total,
                100.0 * s.broken_fraction,
                s.wall_time_s,
                target
            );
            // A summary that cannot be printed (stderr full or closed) is
            // a failed run, never a panic.
            if eprint(&line).is_err() {
                code = code.max(1);
            }
        }
    }
    // The last lines a newcomer sees after the main job: what to run next
    // to look at the file just written.
    if !cli.quiet
        && code == 0
        && let Some(text) = progress::look_at_it(&targets, &progress::Viewers::find())
        && eprint(&text).is_err()
    {
        code = 1;
    }
    Ok(code)
}

/// The source with its first message read: when it is the header, every
/// material set is resolved against it (its particle radius and force
/// scale), so that a set that does not fit the recording is refused before
/// any output is opened. Any other first message is left to the replay,
/// which reports it.
fn header_checked(
    mut source: Box<dyn protocol::MessageSource>,
    sets: &[MaterialSource],
) -> Result<Box<dyn protocol::MessageSource>, DemError> {
    let first = source.next_message();
    if let Some(Ok(Message::Header(h))) = &first {
        for m in sets {
            m.resolve(h.particle_radius_m, h.force_scale_n)?;
        }
    }
    Ok(Box::new(Peeked {
        first: Some(first),
        rest: source,
    }))
}

/// A source whose first message was read already.
struct Peeked {
    first: Option<Option<Result<Message, protocol::ProtocolError>>>,
    rest: Box<dyn protocol::MessageSource>,
}

impl protocol::MessageSource for Peeked {
    fn next_message(&mut self) -> Option<Result<Message, protocol::ProtocolError>> {
        match self.first.take() {
            Some(first) => first,
            None => self.rest.next_message(),
        }
    }
}

/// What the reader hands each replay.
type Item = Result<Message, InputError>;

/// Receive with a timeout so that a replay waiting for input still notices
/// an interrupt.
fn channel_items(rx: Receiver<Item>) -> impl Iterator<Item = Item> {
    let mut stopped = false;
    std::iter::from_fn(move || {
        if stopped {
            return None;
        }
        loop {
            if protocol::interrupt::requested() {
                stopped = true;
                return Some(Err(InputError::Interrupted));
            }
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(item) => {
                    if item.is_err() {
                        stopped = true;
                    }
                    return Some(item);
                }
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => return None,
            }
        }
    })
}

fn fan_out(
    mut source: Box<dyn protocol::MessageSource>,
    sets: &[MaterialSource],
    sinks: Vec<Box<dyn MessageSink>>,
    kernel_threads: usize,
    timing: bool,
) -> Vec<RunSummary> {
    let (senders, receivers): (Vec<SyncSender<Item>>, Vec<Receiver<Item>>) = (0..sets.len())
        .map(|_| sync_channel(FANOUT_CAPACITY))
        .unzip();
    // The reader is not joined: on an interrupt it may be blocked in a read
    // of stdin, and the process exits once the outputs are final.
    std::thread::Builder::new()
        .name("reader".into())
        .spawn(move || {
            let mut live: Vec<Option<SyncSender<Item>>> = senders.into_iter().map(Some).collect();
            for item in source_items(source.as_mut()) {
                let last = item.is_err();
                for slot in live.iter_mut() {
                    if let Some(tx) = slot {
                        // A replay that stopped early has dropped its receiver.
                        if tx.send(item.clone()).is_err() {
                            *slot = None;
                        }
                    }
                }
                if last || live.iter().all(Option::is_none) {
                    break;
                }
            }
        })
        .expect("spawn the reader thread");
    std::thread::scope(|s| {
        let handles: Vec<_> = sets
            .iter()
            .zip(sinks)
            .zip(receivers)
            .map(|((set, mut sink), rx)| {
                std::thread::Builder::new()
                    .name(set.name.clone())
                    .spawn_scoped(s, move || {
                        replay_with(
                            channel_items(rx),
                            set,
                            sink.as_mut(),
                            kernel_threads,
                            timing,
                        )
                    })
                    .expect("spawn a replay thread")
            })
            .collect();
        handles
            .into_iter()
            .zip(sets)
            .map(|(h, set)| {
                h.join().unwrap_or_else(|_| RunSummary {
                    material: set.name.clone(),
                    bonds_total: 0,
                    cracks_normal: 0,
                    cracks_shear: 0,
                    first_period: Default::default(),
                    second_period: Default::default(),
                    broken_fraction: 0.0,
                    frames: 0,
                    dem_steps_total: 0,
                    time_step_s: 0.0,
                    mass_scaling: 1.0,
                    wall_time_s: 0.0,
                    effects: Vec::new(),
                    status: protocol::RunStatus::Failed(
                        "internal error: the replay thread panicked".into(),
                    ),
                })
            })
            .collect()
    })
}
