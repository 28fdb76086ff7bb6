//! pnm-study against a real Slurm (one node on localhost: `scripts/slurm-local`).
//! Never skipped: without Slurm these tests fail, naming the script.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::*;

const WAIT: Duration = Duration::from_secs(240);

fn require_slurm() {
    let ok = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .map(|o| o.status.success() && !o.stdout.is_empty())
        .unwrap_or(false);
    assert!(
        ok,
        "Slurm is not reachable (sinfo failed): start a one-node cluster on this machine with \
         `scripts/slurm-local` (as root or with sudo), then run the tests again"
    );
}

/// `run --slurm`; returns (array job, gather job).
fn submit(study: &Path) -> (String, String) {
    let o = run(&["run", study.to_str().unwrap(), "--slurm"]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out
        .lines()
        .find(|l| l.starts_with("array job "))
        .unwrap_or_else(|| panic!("{out}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    (words[2].to_string(), words.last().unwrap().to_string())
}

/// Polls squeue until none of `jobs` is pending or running (a finished job
/// leaves squeue; no accounting database is asked).
fn wait_for(jobs: &[&str]) {
    let t0 = Instant::now();
    loop {
        let o = Command::new("squeue")
            .args(["-h", "-o", "%i %T", "-j", &jobs.join(",")])
            .output()
            .expect("squeue");
        let listed = String::from_utf8_lossy(&o.stdout).trim().to_string();
        // squeue refuses ids it has forgotten: those jobs are over too.
        if listed.is_empty() {
            return;
        }
        assert!(
            t0.elapsed() < WAIT,
            "Slurm jobs {jobs:?} still queued after {WAIT:?}: {listed}"
        );
        std::thread::sleep(Duration::from_millis(250));
    }
}

#[test]
fn a_study_on_slurm_gives_the_local_table() {
    require_slurm();
    let dir = scratch("slurm-vs-local");
    let sweep = "[[mechanics.sweep]]\nkey = \"bond.strength_pa\"\nvalues = [\"1.6e4\", \"2e4\"]";
    let regimes = "[\"nonviscous\", \"immobile\"]";
    let on_slurm = study(
        &dir,
        "slurm",
        "[1, 2, 3]",
        regimes,
        sweep,
        "[slurm]\ncpus_per_task = 1\ntime = \"10:00\"",
    );
    let here = study(&dir, "local", "[1, 2, 3]", regimes, sweep, "");
    let t0 = Instant::now();
    let (array, gather) = submit(&on_slurm);
    wait_for(&[&array, &gather]);
    let slurm_s = t0.elapsed().as_secs_f64();
    let slurm_plan = plan(&on_slurm);
    let table = slurm_plan.study.out_dir.join("table.csv");
    let gather_out = slurm_plan.study.out_dir.join("slurm");
    assert!(
        table.is_file(),
        "the gather job wrote no table; its output is in {}",
        gather_out.display()
    );
    let t0 = Instant::now();
    let o = run(&[
        "run",
        here.to_str().unwrap(),
        "--local",
        "--jobs",
        "2",
        "--quiet",
    ]);
    let local_s = t0.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", text(&o));
    let local_table = plan(&here).study.out_dir.join("table.csv");
    let (a, b) = (
        std::fs::read_to_string(&table).unwrap(),
        std::fs::read_to_string(&local_table).unwrap(),
    );
    assert_eq!(a.lines().count(), 1 + 2 * 2, "{a}");
    assert_eq!(a, b, "Slurm and local tables differ");
    eprintln!(
        "small study (6 dryings, 12 replays): Slurm {slurm_s:.1} s, local --jobs 2 {local_s:.1} s"
    );
}

#[test]
fn a_task_cancelled_mid_run_is_redone_and_nothing_else() {
    require_slurm();
    let dir = scratch("slurm-scancel");
    // Ten times the paper's relaxation: replays long enough to be caught running.
    let s = study(
        &dir,
        "k",
        "[1, 2]",
        "[\"nonviscous\"]",
        "set = [\"relaxation.max_steps=5000\"]",
        "",
    );
    let plan = plan(&s);
    let (array, gather) = submit(&s);
    // The first task seen replaying is cancelled (scancel of its array element).
    let t0 = Instant::now();
    let victim = loop {
        if let Some(t) = runs_log(&plan).iter().find_map(|l| {
            l.ends_with(" replaying")
                .then(|| plan.tasks.iter().find(|t| l.contains(&t.id)))
                .flatten()
        }) {
            break t.clone();
        }
        assert!(t0.elapsed() < WAIT, "no task started replaying");
        std::thread::sleep(Duration::from_millis(100));
    };
    std::thread::sleep(Duration::from_millis(500));
    let o = Command::new("scancel")
        .arg(format!("{array}_{}", victim.index))
        .output()
        .unwrap();
    assert!(o.status.success(), "scancel: {}", text(&o));
    wait_for(&[&array, &gather]);
    assert!(
        !study::task::Status::of(&victim).is_complete(),
        "the cancelled task {} finished anyway",
        victim.id
    );
    let others: Vec<&str> = plan
        .tasks
        .iter()
        .filter(|t| t.id != victim.id)
        .map(|t| t.id.as_str())
        .collect();
    for t in plan.tasks.iter().filter(|t| t.id != victim.id) {
        assert!(
            study::task::Status::of(t).is_complete(),
            "{} did not complete",
            t.id
        );
    }
    let before = mtimes(&plan, &others);
    let log_len = runs_log(&plan).len();

    let (array2, gather2) = submit(&s);
    wait_for(&[&array2, &gather2]);
    assert!(
        study::task::Status::of(&victim).is_complete(),
        "{} was not redone",
        victim.id
    );
    assert_eq!(
        before,
        mtimes(&plan, &others),
        "a complete task was recomputed"
    );
    let second: Vec<String> = runs_log(&plan).split_off(log_len);
    assert!(
        second
            .iter()
            .any(|l| l.contains(&victim.id) && l.contains(" ran ")),
        "{second:?}"
    );
    assert!(
        !second.iter().any(|l| others.iter().any(|o| l.contains(o))),
        "the second submission touched other tasks: {second:?}"
    );
    assert!(second.iter().any(|l| l.contains("(1 tasks)")), "{second:?}");
    assert!(
        plan.study.out_dir.join("table.csv").is_file(),
        "the second gather job wrote no table"
    );
}
