//! `pnm-study`: plan, run (here or on Slurm) and gather a study.
//! Reference: `study/README.md`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use study::error::{EXIT_FAILURE, EXIT_USAGE};
use study::study_file::check_slurm;
use study::{Binaries, Plan, Result, Study, StudyError, gather, local, slurm, task};

#[derive(Parser)]
#[command(
    version,
    about = "Studies of pnm-producer and dem-consumer: seeds × regimes × material sets, run here or as a Slurm job array"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Write the task list (<output.dir>/tasks.json) and print what the study costs
    Plan { study: PathBuf },
    /// Run the tasks that are not complete, here or on Slurm
    Run(RunArgs),
    /// Print every task's state (complete, missing, incomplete and why)
    Status { study: PathBuf },
    /// Write the study table (table.csv, table.md, table.png in <output.dir>)
    Gather { study: PathBuf },
    /// One task (what a Slurm array element runs)
    #[command(hide = true)]
    Task {
        study: PathBuf,
        #[arg(long)]
        index: usize,
        /// Refuse when the task at --index has another id (the study changed)
        #[arg(long)]
        expect_id: Option<String>,
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
}

#[derive(Args)]
#[group(skip)]
#[command(group(clap::ArgGroup::new("where").required(true).args(["local", "slurm"])))]
struct RunArgs {
    study: PathBuf,
    /// Run on this machine
    #[arg(long)]
    local: bool,
    /// Submit a Slurm job array and a gather job that depends on it
    #[arg(long)]
    slurm: bool,
    /// Tasks at once with --local (default: the number of cores)
    #[arg(long, requires = "local")]
    jobs: Option<usize>,
    /// Slurm partition (default: slurm.partition, else the cluster's default)
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
    /// Time limit of each array element, e.g. 1:00:00 (default: slurm.time)
    #[arg(long, requires = "slurm")]
    time: Option<String>,
    /// CPUs of each array element, its replays' --threads (default: slurm.cpus_per_task, else 1)
    #[arg(long, requires = "slurm")]
    cpus_per_task: Option<u32>,
    /// Print only errors
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = protocol::interrupt::install() {
        eprintln!("pnm-study: {e}");
        return ExitCode::from(EXIT_FAILURE);
    }
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("pnm-study: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn plan(path: &std::path::Path) -> Result<(Plan, Binaries)> {
    let study = Study::load(path)?;
    let binaries = Binaries::locate()?;
    Ok((Plan::new(&study, &binaries)?, binaries))
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Cmd::Plan { study } => {
            let (plan, _) = plan(&study)?;
            let path = plan.write()?;
            println!("{}", plan.describe());
            println!("tasks: {}", path.display());
        }
        Cmd::Status { study } => {
            let (plan, _) = plan(&study)?;
            let mut complete = 0;
            for t in &plan.tasks {
                let s = task::Status::of(t);
                if s.is_complete() {
                    complete += 1;
                }
                println!(
                    "{:>5} {} drying {:?}, replays {:?}",
                    t.index, t.id, s.drying, s.replays
                );
            }
            println!("{complete} of {} tasks complete", plan.tasks.len());
        }
        Cmd::Run(a) => {
            let (plan, binaries) = plan(&a.study)?;
            plan.write()?;
            if !a.quiet {
                eprintln!("{}", plan.describe());
            }
            if a.local {
                let jobs = a.jobs.unwrap_or_else(local::cores);
                if jobs == 0 {
                    eprintln!("pnm-study: --jobs must be at least 1");
                    return Ok(ExitCode::from(EXIT_USAGE));
                }
                let report = local::run(&plan, &binaries, jobs, a.quiet);
                for f in &report.failed {
                    report_failure(f);
                }
                if protocol::interrupt::requested() {
                    eprintln!(
                        "pnm-study: interrupted; {} tasks not started",
                        report.not_started
                    );
                    return Ok(ExitCode::from(protocol::interrupt::exit_code() as u8));
                }
                let report = report.into_result(plan.tasks.len())?;
                let (_, w) = gather::write(&plan)?;
                if !a.quiet {
                    eprintln!(
                        "{} ran, {} skipped; table: {} ({}, {})",
                        report.ran,
                        report.skipped,
                        w.markdown.display(),
                        w.csv.display(),
                        w.png.display()
                    );
                }
            } else {
                let mut settings = plan.study.slurm.clone();
                settings.partition = a.partition.or(settings.partition);
                settings.time = a.time.or(settings.time);
                settings.cpus_per_task = a.cpus_per_task.unwrap_or(settings.cpus_per_task);
                check_slurm(&settings).map_err(|(key, reason)| StudyError::Invalid {
                    file: plan.study.file.clone(),
                    key: format!("--{} (slurm.{key})", key.replace('_', "-")),
                    reason,
                })?;
                let sub = slurm::submit(&plan, &binaries, &settings)?;
                match (&sub.array_job, &sub.gather_job) {
                    (Some(a), Some(g)) => {
                        println!(
                            "array job {a} ({} tasks), gather job {g}",
                            sub.indices.len()
                        );
                        println!("script: {}", sub.array_script.display());
                        println!(
                            "watch: squeue -j {a},{g}; table when done: {}",
                            plan.study.out_dir.join("table.md").display()
                        );
                    }
                    _ => println!(
                        "all {} tasks complete, nothing submitted; `pnm-study gather {}` writes the table",
                        plan.tasks.len(),
                        a.study.display()
                    ),
                }
            }
        }
        Cmd::Gather { study } => {
            let (plan, _) = plan(&study)?;
            let (_, w) = gather::write(&plan)?;
            println!(
                "table: {} ({}, {})",
                w.markdown.display(),
                w.csv.display(),
                w.png.display()
            );
        }
        Cmd::Task {
            study,
            index,
            expect_id,
            threads,
        } => {
            let (plan, binaries) = plan(&study)?;
            let t = plan.tasks.get(index).ok_or_else(|| StudyError::Invalid {
                file: plan.study.file.clone(),
                key: "--index".into(),
                reason: format!(
                    "the study has {} tasks (0 to {})",
                    plan.tasks.len(),
                    plan.tasks.len().saturating_sub(1)
                ),
            })?;
            if let Some(expected) = expect_id
                && expected != t.id
            {
                return Err(StudyError::PlanChanged {
                    file: plan.study.file.clone(),
                    index,
                    expected,
                    actual: t.id.clone(),
                });
            }
            match task::run(t, &binaries, threads, &study::runs_log(&plan.study)) {
                Ok(task::Outcome::Skipped) => println!("{}: complete, skipped", t.id),
                Ok(task::Outcome::Ran { wall_s, .. }) => {
                    println!("{}: done in {wall_s:.1} s", t.id)
                }
                Err(f) => {
                    report_failure(&f);
                    if protocol::interrupt::requested() {
                        return Ok(ExitCode::from(protocol::interrupt::exit_code() as u8));
                    }
                    return Ok(ExitCode::from(EXIT_FAILURE));
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One failed task on stderr: its id, why, and where its log is.
fn report_failure(f: &study::task::Failure) {
    eprintln!(
        "pnm-study: task {} failed: {}; log: {}",
        f.id,
        f.reason,
        f.log.display()
    );
}
