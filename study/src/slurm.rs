//! `run --slurm`: an `sbatch` array script with one element per task that
//! is not complete yet (each runs `pnm-study task`, which skips what is
//! complete by the same rule as `run --local`), submitted with
//! `sbatch --parsable`, then a gather job with `--dependency=afterany` on
//! the array, so the table is written (or its missing tasks listed) however
//! the elements ended. Only `sbatch` is called: no accounting database
//! (`sacct`) is needed. The outputs must be on a file system the compute
//! nodes share with the submitting host, as Slurm clusters have.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::binaries::Binaries;
use crate::error::{Result, StudyError};
use crate::plan::Plan;
use crate::study_file::SlurmSettings;
use crate::task::{Status, shell_quote};

/// What `run --slurm` submitted.
#[derive(Debug, Clone)]
pub struct Submission {
    pub array_script: PathBuf,
    pub gather_script: PathBuf,
    /// Array indices (task indices) submitted; empty when all were complete.
    pub indices: Vec<usize>,
    pub array_job: Option<String>,
    pub gather_job: Option<String>,
}

/// Writes both scripts and submits them (nothing is submitted when every
/// task is complete).
pub fn submit(plan: &Plan, binaries: &Binaries, settings: &SlurmSettings) -> Result<Submission> {
    let study = &plan.study;
    let out = &study.out_dir;
    if out.to_string_lossy().contains(char::is_whitespace) {
        return Err(StudyError::Invalid {
            file: study.file.clone(),
            key: "output.dir".into(),
            reason: format!(
                "{} contains white space, which #SBATCH lines cannot carry",
                out.display()
            ),
        });
    }
    let exe = std::env::current_exe().map_err(|e| StudyError::io("pnm-study", e))?;
    let indices: Vec<usize> = plan
        .tasks
        .iter()
        .filter(|t| !Status::of(t).is_complete())
        .map(|t| t.index)
        .collect();
    let dir = out.join("slurm");
    std::fs::create_dir_all(&dir).map_err(|e| StudyError::io(&dir, e))?;
    let array_script = dir.join(format!("{}-array.sbatch", study.name));
    let gather_script = dir.join(format!("{}-gather.sbatch", study.name));
    crate::write_file(
        &array_script,
        array(plan, binaries, settings, &exe, &indices).as_bytes(),
    )?;
    crate::write_file(&gather_script, gather(plan, settings, &exe).as_bytes())?;
    let mut sub = Submission {
        array_script,
        gather_script,
        indices,
        array_job: None,
        gather_job: None,
    };
    if sub.indices.is_empty() {
        return Ok(sub);
    }
    let array_job = sbatch(&[], &sub.array_script)?;
    let gather_job = sbatch(
        &[format!("--dependency=afterany:{array_job}")],
        &sub.gather_script,
    )?;
    crate::task::note(
        &crate::runs_log(study),
        "slurm",
        &format!(
            "submitted array job {array_job} ({} tasks), gather job {gather_job}",
            sub.indices.len()
        ),
    );
    sub.array_job = Some(array_job);
    sub.gather_job = Some(gather_job);
    Ok(sub)
}

/// `0-3,5,7-8`: Slurm's `--array` spelling of a sorted index list.
pub fn ranges(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            indices[i].to_string()
        } else {
            format!("{}-{}", indices[i], indices[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

fn header(settings: &SlurmSettings, lines: &mut Vec<String>) {
    if let Some(p) = &settings.partition {
        lines.push(format!("#SBATCH --partition={p}"));
    }
    if let Some(t) = &settings.time {
        lines.push(format!("#SBATCH --time={t}"));
    }
    for a in &settings.sbatch_args {
        lines.push(format!("#SBATCH {a}"));
    }
}

/// The array script.
pub fn array(
    plan: &Plan,
    binaries: &Binaries,
    settings: &SlurmSettings,
    exe: &Path,
    indices: &[usize],
) -> String {
    let study = &plan.study;
    let slurm_dir = study.out_dir.join("slurm");
    let mut l = vec![
        "#!/bin/bash".to_string(),
        format!(
            "# Written by `pnm-study run --slurm` for {}.",
            study.file.display()
        ),
        "# One array element per drying task: its drying, then its replays against every".into(),
        "# material set in one dem-consumer with the element's CPUs as --threads. An element"
            .into(),
        "# whose outputs are complete does nothing, so resubmitting redoes only what is missing."
            .into(),
        format!("#SBATCH --job-name=pnm-study-{}", study.name),
        format!("#SBATCH --array={}", ranges(indices)),
        "#SBATCH --ntasks=1".into(),
        format!("#SBATCH --cpus-per-task={}", settings.cpus_per_task),
        format!(
            "#SBATCH --output={}/{}-%A_%a.out",
            slurm_dir.display(),
            study.name
        ),
    ];
    header(settings, &mut l);
    l.push("set -euo pipefail".into());
    l.push("# Task ids by index as planned at submission: a study edited since is refused.".into());
    l.push("IDS=(".into());
    for t in &plan.tasks {
        l.push(format!("  [{}]={}", t.index, shell_quote(&t.id)));
    }
    l.push(")".into());
    l.push(format!(
        "export PNM_PRODUCER={}",
        shell_quote(&binaries.producer.display().to_string())
    ));
    l.push(format!(
        "export DEM_CONSUMER={}",
        shell_quote(&binaries.consumer.display().to_string())
    ));
    l.push(format!(
        "exec {} task {} --index \"$SLURM_ARRAY_TASK_ID\" --expect-id \"${{IDS[$SLURM_ARRAY_TASK_ID]}}\" \
         --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"",
        shell_quote(&exe.display().to_string()),
        shell_quote(&study.file.display().to_string())
    ));
    l.join("\n") + "\n"
}

/// The gather script (submitted with a dependency on the array).
pub fn gather(plan: &Plan, settings: &SlurmSettings, exe: &Path) -> String {
    let study = &plan.study;
    let slurm_dir = study.out_dir.join("slurm");
    let mut l = vec![
        "#!/bin/bash".to_string(),
        format!(
            "# Written by `pnm-study run --slurm`: the table of {}.",
            study.file.display()
        ),
        format!("#SBATCH --job-name=pnm-study-{}-gather", study.name),
        "#SBATCH --ntasks=1".into(),
        "#SBATCH --cpus-per-task=1".into(),
        format!(
            "#SBATCH --output={}/{}-gather-%j.out",
            slurm_dir.display(),
            study.name
        ),
    ];
    header(settings, &mut l);
    l.push(format!(
        "exec {} gather {}",
        shell_quote(&exe.display().to_string()),
        shell_quote(&study.file.display().to_string())
    ));
    l.join("\n") + "\n"
}

/// `sbatch --parsable [extra] script`; returns the job id.
fn sbatch(extra: &[String], script: &Path) -> Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(extra)
        .arg(script)
        .output()
        .map_err(|e| {
            StudyError::Slurm(if e.kind() == std::io::ErrorKind::NotFound {
                "sbatch not found on PATH: run on a Slurm submit host, or set up a one-node \
                 cluster on this machine with scripts/slurm-local"
                    .into()
            } else {
                format!("cannot run sbatch: {e}")
            })
        })?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(StudyError::Slurm(format!(
            "sbatch {} failed ({}): {}",
            script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    // --parsable prints `jobid` or `jobid;cluster`.
    let id = stdout.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(StudyError::Slurm(format!(
            "sbatch {} printed {stdout:?}, not a job id",
            script.display()
        )));
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_ranges() {
        assert_eq!(ranges(&[0, 1, 2, 3, 5, 7, 8]), "0-3,5,7-8");
        assert_eq!(ranges(&[4]), "4");
        assert_eq!(ranges(&[]), "");
    }
}
