//! pnm-study without Slurm: planning, bad study files, resuming, failures.

mod common;

use common::*;

#[test]
fn planning_twice_gives_the_same_tasks_and_names() {
    let dir = scratch("plan-determinism");
    let s = study(
        &dir,
        "p",
        "{ first = 1, last = 3 }",
        "[\"nonviscous\", \"immobile\"]",
        "",
        "",
    );
    let o = run(&["plan", s.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("6 dryings") && out.contains("6 replays") && out.contains("core-hours"),
        "{out}"
    );
    let tasks = dir.join("out-p/tasks.json");
    let first = std::fs::read(&tasks).unwrap();
    // From another working directory, with the study named by a relative path.
    let o = std::process::Command::new(pnm_study())
        .current_dir(&dir)
        .args(["plan", "p.toml"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        first,
        std::fs::read(&tasks).unwrap(),
        "re-planning changed tasks.json"
    );
    let plan = plan(&s);
    let ids: Vec<&str> = plan.tasks.iter().map(|t| t.id.as_str()).collect();
    assert!(ids[0].starts_with("default-nonviscous-seed1-"), "{ids:?}");
    let mut unique = ids.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), 6, "{ids:?}");
}

#[test]
fn a_changed_input_changes_the_names() {
    let dir = scratch("plan-names");
    let a = plan(&study(&dir, "a", "[1]", "[\"nonviscous\"]", "", ""));
    let b = plan(&study(
        &dir,
        "b",
        "[1]",
        "[\"nonviscous\"]",
        "set = [\"relaxation.max_steps=400\"]",
        "",
    ));
    // Same drying (other study, same inputs): same task id; other mechanics: other replay directory.
    assert_eq!(a.tasks[0].id, b.tasks[0].id);
    assert_ne!(
        a.tasks[0].replay_dir.file_name(),
        b.tasks[0].replay_dir.file_name()
    );
    let c = plan(&study(&dir, "c", "[2]", "[\"nonviscous\"]", "", ""));
    assert_ne!(a.tasks[0].id, c.tasks[0].id);
}

/// Each bad study is refused with exit 2 before anything runs, naming the
/// file, the key and what is allowed.
#[test]
fn bad_study_files_are_refused_clearly() {
    let dir = scratch("bad-studies");
    let cases: &[(&str, &str, &str, &str, &[&str])] = &[
        (
            "regime",
            "[1]",
            "[\"wet\"]",
            "",
            &["drying.regimes", "wet", "nonviscous", "immobile", "viscous"],
        ),
        (
            "seeds",
            "\"1-3\"",
            "[\"nonviscous\"]",
            "",
            &["drying.seeds", "first = 1, last = 10"],
        ),
        (
            "range",
            "{ first = 5, last = 2 }",
            "[\"nonviscous\"]",
            "",
            &["drying.seeds", "empty"],
        ),
        (
            "dupseed",
            "[1, 1]",
            "[\"nonviscous\"]",
            "",
            &["drying.seeds", "twice"],
        ),
        (
            "unknownkey",
            "[1]",
            "[\"nonviscous\"]",
            "colour = 3",
            &["colour", "materials", "set", "sweep"],
        ),
        (
            "setkey",
            "[1]",
            "[\"nonviscous\"]",
            "set = [\"bond.colour=1\"]",
            &["mechanics", "dem-consumer", "colour", "strength_pa"],
        ),
        (
            "sweepname",
            "[1]",
            "[\"nonviscous\"]",
            "[[mechanics.sweep]]\nkey = \"name\"\nvalues = [\"x\"]",
            &["mechanics.sweep[0].key", "name"],
        ),
    ];
    for (name, seeds, regimes, mechanics, needles) in cases {
        let s = study(&dir, name, seeds, regimes, mechanics, "");
        let o = run(&["plan", s.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(s.to_str().unwrap()),
            "{name}: no file name in {err}"
        );
        for n in *needles {
            assert!(err.contains(n), "{name}: {n:?} missing in {err}");
        }
        assert!(
            !dir.join(format!("out-{name}")).exists(),
            "{name}: wrote outputs"
        );
    }
    // Drying keys are checked by pnm-producer, before anything runs.
    let s = study(&dir, "dryset", "[1]", "[\"nonviscous\"]", "", "");
    let text_ = std::fs::read_to_string(&s).unwrap().replace(
        "regimes = [\"nonviscous\"]",
        "regimes = [\"nonviscous\"]\nset = [\"liquid.colour=3\"]",
    );
    std::fs::write(&s, text_).unwrap();
    let o = run(&["run", s.to_str().unwrap(), "--slurm"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("pnm-producer")
            && err.contains("liquid.colour")
            && err.contains("liquid.regime"),
        "{err}"
    );
    // Bad Slurm settings, from the file or the flags.
    let s = study(
        &dir,
        "slurmtime",
        "[1]",
        "[\"nonviscous\"]",
        "",
        "[slurm]\ntime = \"1h\"",
    );
    let o = run(&["plan", s.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("slurm.time"),
        "{}",
        text(&o)
    );
    let s = study(&dir, "flagcpus", "[1]", "[\"nonviscous\"]", "", "");
    let o = run(&[
        "run",
        s.to_str().unwrap(),
        "--slurm",
        "--cpus-per-task",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("cpus-per-task"),
        "{}",
        text(&o)
    );
    // A missing binary is named with the variable to set: a pnm-study with
    // no binaries beside it and none in the environment.
    let lone = dir.join("pnm-study");
    std::fs::copy(pnm_study(), &lone).unwrap();
    let o = std::process::Command::new(&lone)
        .args(["plan", s.to_str().unwrap()])
        .env_remove("PNM_PRODUCER")
        .env_remove("DEM_CONSUMER")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("pnm-producer not found") && err.contains("PNM_PRODUCER"),
        "{err}"
    );
}

#[test]
fn a_complete_task_is_skipped_and_a_cut_one_redone() {
    let dir = scratch("resume");
    let s = study(&dir, "r", "[1, 2]", "[\"nonviscous\"]", "", "");
    let o = run(&[
        "run",
        s.to_str().unwrap(),
        "--local",
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let plan = plan(&s);
    let table = std::fs::read(plan.study.out_dir.join("table.csv")).unwrap();
    let ids: Vec<&str> = plan.tasks.iter().map(|t| t.id.as_str()).collect();
    let before = mtimes(&plan, &ids);

    // Again: nothing recomputed.
    let o = run(&["run", s.to_str().unwrap(), "--local", "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(before, mtimes(&plan, &ids));
    let log = runs_log(&plan);
    assert_eq!(
        log.iter()
            .filter(|l| l.ends_with("skipped (complete)"))
            .count(),
        2,
        "{log:?}"
    );

    // Task 1's replay cut short as by a kill (no summary section), with the
    // temporary file of a killed writer beside it; task 0's drying ended
    // "interrupted" (as after SIGTERM).
    let t1 = &plan.tasks[1];
    let bytes = std::fs::read(&t1.replays[0].path).unwrap();
    std::fs::write(&t1.replays[0].path, &bytes[..bytes.len() / 2]).unwrap();
    let leftover = t1.replay_dir.join(format!(
        ".{}.partial-999999",
        t1.replays[0].path.file_name().unwrap().to_string_lossy()
    ));
    std::fs::write(&leftover, b"junk").unwrap();
    let t0 = &plan.tasks[0];
    let producer = pnm_study().parent().unwrap().join("pnm-producer");
    let interrupted = std::process::Command::new("bash")
        .arg("-c")
        .arg(format!(
            "timeout -s TERM 0.001 {} --scene {} --out {} --quiet; true",
            producer.display(),
            workspace_root()
                .join("scenes/table3-monte-carlo.toml")
                .display(),
            t0.drying.display()
        ))
        .status()
        .unwrap();
    assert!(interrupted.success());
    let st = study::task::Status::of(t0);
    if st.drying.is_complete() {
        // The signal came too late to interrupt it: make it incomplete by hand.
        std::fs::write(&t0.drying, b"").unwrap();
    }
    assert!(!study::task::Status::of(t0).is_complete());
    assert!(!study::task::Status::of(t1).is_complete());

    let o = run(&["gather", s.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&t0.id) && err.contains(&t1.id), "{err}");

    let o = run(&["run", s.to_str().unwrap(), "--local", "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        !leftover.exists(),
        "the killed writer's file was not removed"
    );
    assert!(study::task::Status::of(t0).is_complete() && study::task::Status::of(t1).is_complete());
    let log = runs_log(&plan);
    let last: Vec<&String> = log
        .iter()
        .rev()
        .take_while(|l| !l.ends_with("skipped (complete)"))
        .collect();
    assert!(
        last.iter()
            .any(|l| l.contains(&t0.id) && l.ends_with("drying")),
        "{log:?}"
    );
    assert!(
        last.iter()
            .any(|l| l.contains(&t1.id) && l.ends_with("replaying")),
        "{log:?}"
    );
    assert!(
        !last
            .iter()
            .any(|l| l.contains(&t1.id) && l.ends_with("drying")),
        "task 1's complete drying was redone: {log:?}"
    );
    assert_eq!(
        table,
        std::fs::read(plan.study.out_dir.join("table.csv")).unwrap(),
        "redone tasks gave another table"
    );
}

#[test]
fn a_failed_task_is_reported_with_its_log_and_the_others_complete() {
    let dir = scratch("failure");
    let s = study(&dir, "f", "[1, 2]", "[\"nonviscous\"]", "", "");
    // A producer that fails for seed 2 (and behaves for everything else).
    let real = pnm_study().parent().unwrap().join("pnm-producer");
    let fake = dir.join("pnm-producer");
    std::fs::write(
        &fake,
        format!(
            "#!/bin/sh\ncase \"$*\" in *\"--seed 2 \"*) echo 'pnm-producer: error: disk on fire' >&2; exit 1;; esac\nexec {} \"$@\"\n",
            real.display()
        ),
    )
    .unwrap();
    std::process::Command::new("chmod")
        .arg("+x")
        .arg(&fake)
        .status()
        .unwrap();
    let o = run_env(
        &["run", s.to_str().unwrap(), "--local", "--jobs", "1"],
        &[("PNM_PRODUCER", fake.to_str().unwrap())],
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let plan = plan(&s);
    let (good, bad) = (&plan.tasks[0], &plan.tasks[1]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&bad.id)
            && err.contains(bad.log.to_str().unwrap())
            && err.contains("1 of 2 tasks failed"),
        "{err}"
    );
    assert!(
        std::fs::read_to_string(&bad.log)
            .unwrap()
            .contains("disk on fire")
    );
    assert!(
        study::task::Status::of(good).is_complete(),
        "the other task did not run"
    );
    assert!(!plan.study.out_dir.join("table.csv").exists());
}
