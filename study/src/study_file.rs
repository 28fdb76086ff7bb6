//! The study file (TOML): what to dry, what to replay it against, where the
//! outputs go, what to gather and how to ask Slurm for it. Loading checks
//! everything that can be checked without the binaries; the binaries check
//! their own keys when the study is planned ([`crate::plan`]).
//!
//! Relative paths are relative to the study file's directory, so a study
//! means the same from any working directory.

use std::path::{Component, Path, PathBuf};

use serde::Deserialize;

use crate::error::{Result, StudyError};

/// The liquid regimes of `liquid.regime` (pnm-producer's scene key).
pub use protocol::LiquidRegime as Regime;

/// A number the study table reports for every replay (crack counts of the
/// replay's `/dem/summary`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Tensile cracks, whole drying.
    Normal,
    /// Shear cracks, whole drying.
    Shear,
    /// All cracks.
    Total,
    /// Tensile cracks in the first drying period.
    FirstNormal,
    FirstShear,
    /// Tensile cracks in the second drying period.
    SecondNormal,
    SecondShear,
}

impl Quantity {
    /// Every quantity, in table order (the default of `gather.quantities`).
    pub const ALL: [Self; 7] = [
        Self::Normal,
        Self::Shear,
        Self::Total,
        Self::FirstNormal,
        Self::FirstShear,
        Self::SecondNormal,
        Self::SecondShear,
    ];

    /// Column name in the CSV (also the study-file spelling).
    pub fn key(self) -> &'static str {
        match self {
            Self::Normal => "normal",
            Self::Shear => "shear",
            Self::Total => "total",
            Self::FirstNormal => "first_normal",
            Self::FirstShear => "first_shear",
            Self::SecondNormal => "second_normal",
            Self::SecondShear => "second_shear",
        }
    }

    /// Column heading in the Markdown table.
    pub fn label(self) -> &'static str {
        match self {
            Self::Normal => "normal",
            Self::Shear => "shear",
            Self::Total => "total",
            Self::FirstNormal => "1st period normal",
            Self::FirstShear => "1st period shear",
            Self::SecondNormal => "2nd period normal",
            Self::SecondShear => "2nd period shear",
        }
    }

    pub fn of(self, s: &protocol::RunSummary) -> u64 {
        match self {
            Self::Normal => s.cracks_normal,
            Self::Shear => s.cracks_shear,
            Self::Total => s.cracks_normal + s.cracks_shear,
            Self::FirstNormal => s.first_period.normal,
            Self::FirstShear => s.first_period.shear,
            Self::SecondNormal => s.second_period.normal,
            Self::SecondShear => s.second_period.shear,
        }
    }
}

/// One `[[mechanics.sweep]]`: the key swept and its values as
/// dem-consumer's `--sweep KEY=V1,V2,…` gets them.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub key: String,
    pub values: Vec<String>,
}

/// How the Slurm path asks for resources (`[slurm]`, or flags of `run
/// --slurm`, which win).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SlurmSettings {
    pub partition: Option<String>,
    /// `--time` of every array element (Slurm's formats: `MM`, `HH:MM:SS`,
    /// `D-HH:MM`, …).
    pub time: Option<String>,
    /// CPUs of one array element; its replays get `--threads` = this.
    pub cpus_per_task: u32,
    /// Further `sbatch` options written into both scripts (`--account=…`).
    pub sbatch_args: Vec<String>,
}

/// A loaded, checked study. Paths are absolute.
#[derive(Debug, Clone)]
pub struct Study {
    /// The study file (absolute).
    pub file: PathBuf,
    /// The study file's stem: names jobs and the table.
    pub name: String,
    pub out_dir: PathBuf,
    pub scenes: Vec<PathBuf>,
    pub seeds: Vec<u64>,
    pub regimes: Vec<Regime>,
    /// `--set KEY=VALUE` of every drying.
    pub drying_set: Vec<String>,
    pub materials: Vec<PathBuf>,
    /// `--set KEY=VALUE` of every replay.
    pub mechanics_set: Vec<String>,
    pub sweeps: Vec<Sweep>,
    pub quantities: Vec<Quantity>,
    pub slurm: SlurmSettings,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    output: RawOutput,
    drying: RawDrying,
    mechanics: RawMechanics,
    #[serde(default)]
    gather: RawGather,
    #[serde(default)]
    slurm: RawSlurm,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    dir: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDrying {
    scenes: Vec<String>,
    seeds: toml::Value,
    regimes: Vec<Regime>,
    #[serde(default)]
    set: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMechanics {
    materials: Vec<String>,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    sweep: Vec<RawSweep>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    key: String,
    values: Vec<toml::Value>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawGather {
    quantities: Option<Vec<Quantity>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSlurm {
    partition: Option<String>,
    time: Option<String>,
    cpus_per_task: Option<u32>,
    #[serde(default)]
    sbatch_args: Vec<String>,
}

/// Scene keys the study sets itself, per task.
const STUDY_SCENE_KEYS: [(&str, &str); 2] = [
    ("liquid.regime", "drying.regimes"),
    ("network.seed", "drying.seeds"),
];

impl Study {
    /// Reads and checks a study file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| StudyError::io(path, e))?;
        let file = absolute(path)?;
        Self::parse(&file, &text)
    }

    /// Checks the text of a study file that lives at `file` (absolute).
    pub fn parse(file: &Path, text: &str) -> Result<Self> {
        let raw: RawStudy = toml::from_str(text).map_err(|e| StudyError::Parse {
            file: file.to_path_buf(),
            message: match e.span().and_then(|s| key_at(text, s.start)) {
                Some(key) => format!("{key}: {}", e.to_string().trim_end()),
                None => e.to_string().trim_end().to_string(),
            },
        })?;
        let invalid = |key: &str, reason: String| StudyError::Invalid {
            file: file.to_path_buf(),
            key: key.to_string(),
            reason,
        };
        let base = file.parent().unwrap_or(Path::new("/"));
        let name = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "study".into());

        if raw.output.dir.trim().is_empty() {
            return Err(invalid("output.dir", "must name a directory".into()));
        }
        let out_dir = normalise(&base.join(&raw.output.dir));

        let scenes = input_files(&raw.drying.scenes, base, "drying.scenes", &invalid)?;
        let seeds = seeds(&raw.drying.seeds).map_err(|e| invalid("drying.seeds", e.to_string()))?;
        if raw.drying.regimes.is_empty() {
            return Err(invalid(
                "drying.regimes",
                "needs at least one of \"nonviscous\", \"immobile\", \"viscous\"".into(),
            ));
        }
        if has_duplicates(&raw.drying.regimes, |r| r.as_str()) {
            return Err(invalid("drying.regimes", "lists a regime twice".into()));
        }
        let regimes = raw.drying.regimes.clone();
        overrides(&raw.drying.set, "drying.set", &invalid)?;
        for entry in &raw.drying.set {
            let key = entry.split_once('=').map_or("", |(k, _)| k.trim());
            if let Some((_, by)) = STUDY_SCENE_KEYS.iter().find(|(k, _)| *k == key) {
                return Err(invalid(
                    "drying.set",
                    format!("{entry:?}: {key} is set per task from {by}; give it there"),
                ));
            }
        }

        let materials = input_files(
            &raw.mechanics.materials,
            base,
            "mechanics.materials",
            &invalid,
        )?;
        overrides(&raw.mechanics.set, "mechanics.set", &invalid)?;
        if raw
            .mechanics
            .set
            .iter()
            .any(|e| e.split_once('=').is_some_and(|(k, _)| k.trim() == "name"))
        {
            return Err(invalid(
                "mechanics.set",
                "name names the outputs; give it in the material file".into(),
            ));
        }
        let mut sweeps = Vec::new();
        for (i, s) in raw.mechanics.sweep.iter().enumerate() {
            let key = format!("mechanics.sweep[{i}]");
            let k = s.key.trim();
            if k.is_empty() || k.contains(['=', ',']) || k.contains(char::is_whitespace) {
                return Err(invalid(
                    &format!("{key}.key"),
                    format!("{:?} is not a dotted material key", s.key),
                ));
            }
            if k == "name" {
                return Err(invalid(
                    &format!("{key}.key"),
                    "name cannot be swept (it names the outputs)".into(),
                ));
            }
            if sweeps.iter().any(|x: &Sweep| x.key == k) {
                return Err(invalid(
                    &format!("{key}.key"),
                    format!("{k} is swept twice"),
                ));
            }
            if s.values.is_empty() {
                return Err(invalid(
                    &format!("{key}.values"),
                    "needs at least one value".into(),
                ));
            }
            let mut values = Vec::new();
            for v in &s.values {
                let text = sweep_value(v).ok_or_else(|| {
                    invalid(
                        &format!("{key}.values"),
                        format!("{v} is not a number, a bool or a string without commas"),
                    )
                })?;
                if values.contains(&text) {
                    return Err(invalid(
                        &format!("{key}.values"),
                        format!("{text} is given twice"),
                    ));
                }
                values.push(text);
            }
            sweeps.push(Sweep {
                key: k.to_string(),
                values,
            });
        }

        let quantities = raw
            .gather
            .quantities
            .unwrap_or_else(|| Quantity::ALL.to_vec());
        if quantities.is_empty() {
            return Err(invalid(
                "gather.quantities",
                "needs at least one quantity (or leave it out for all)".into(),
            ));
        }
        if has_duplicates(&quantities, |q| q.key()) {
            return Err(invalid(
                "gather.quantities",
                "lists a quantity twice".into(),
            ));
        }

        let slurm = SlurmSettings {
            partition: raw.slurm.partition,
            time: raw.slurm.time,
            cpus_per_task: raw.slurm.cpus_per_task.unwrap_or(1),
            sbatch_args: raw.slurm.sbatch_args,
        };
        check_slurm(&slurm).map_err(|(k, r)| invalid(&format!("slurm.{k}"), r))?;

        Ok(Self {
            file: file.to_path_buf(),
            name,
            out_dir,
            scenes,
            seeds,
            regimes,
            drying_set: raw.drying.set,
            materials,
            mechanics_set: raw.mechanics.set,
            sweeps,
            quantities,
            slurm,
        })
    }
}

/// Checks Slurm settings (from the file or from flags); the error names the
/// key (without `slurm.`) and why.
pub fn check_slurm(s: &SlurmSettings) -> std::result::Result<(), (&'static str, String)> {
    if let Some(p) = &s.partition
        && (p.is_empty() || p.contains(|c: char| c.is_whitespace() || c == ','))
    {
        return Err(("partition", format!("{p:?} is not a partition name")));
    }
    if let Some(t) = &s.time {
        let ok = t.eq_ignore_ascii_case("infinite")
            || t.eq_ignore_ascii_case("unlimited")
            || (!t.is_empty()
                && t.chars()
                    .all(|c| c.is_ascii_digit() || c == ':' || c == '-')
                && t.starts_with(|c: char| c.is_ascii_digit()));
        if !ok {
            return Err((
                "time",
                format!(
                    "{t:?} is not a Slurm time limit (minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM, \
                     D-HH:MM:SS or UNLIMITED)"
                ),
            ));
        }
    }
    if s.cpus_per_task == 0 {
        return Err(("cpus_per_task", "must be at least 1".into()));
    }
    if let Some(a) = s
        .sbatch_args
        .iter()
        .find(|a| !a.starts_with('-') || a.contains('\n'))
    {
        return Err((
            "sbatch_args",
            format!("{a:?} is not an sbatch option (--name=value)"),
        ));
    }
    Ok(())
}

/// The dotted key whose value holds byte `offset` of a TOML text: the key
/// of the nearest `key =` line at or above it, inside the nearest table
/// header above that. The parser's message shows the line but not the
/// table it belongs to; users look keys up by their dotted names.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let before = text.get(..offset.min(text.len()))?;
    let line_end = text[before.len()..]
        .find('\n')
        .map_or(text.len(), |i| before.len() + i);
    let lines: Vec<&str> = text[..line_end].lines().collect();
    let mut key = None;
    for l in lines.iter().rev() {
        let t = l.trim_start();
        if t.starts_with('[') {
            let table = t.trim_start_matches('[').split(']').next()?.trim();
            return Some(match key {
                Some(k) => format!("{table}.{k}"),
                None => table.to_string(),
            });
        }
        if key.is_none()
            && !t.starts_with('#')
            && let Some((k, _)) = t.split_once('=')
        {
            key = Some(k.trim().to_string());
        }
    }
    key
}

fn has_duplicates<T>(v: &[T], key: impl Fn(&T) -> &str) -> bool {
    let mut seen = std::collections::BTreeSet::new();
    v.iter().any(|x| !seen.insert(key(x).to_string()))
}

/// Input files named relative to the study file; each must exist.
fn input_files(
    list: &[String],
    base: &Path,
    key: &str,
    invalid: &dyn Fn(&str, String) -> StudyError,
) -> Result<Vec<PathBuf>> {
    if list.is_empty() {
        return Err(invalid(key, "needs at least one file".into()));
    }
    let mut out: Vec<PathBuf> = Vec::new();
    for (i, p) in list.iter().enumerate() {
        let path = normalise(&base.join(p));
        if !path.is_file() {
            return Err(invalid(
                &format!("{key}[{i}]"),
                format!(
                    "{} is not a file (paths are relative to the study file)",
                    path.display()
                ),
            ));
        }
        if out.contains(&path) {
            return Err(invalid(
                &format!("{key}[{i}]"),
                format!("{p} is listed twice"),
            ));
        }
        out.push(path);
    }
    Ok(out)
}

/// `KEY=VALUE` overrides, checked for shape only (the binaries check the
/// keys when the study is planned).
fn overrides(
    list: &[String],
    key: &str,
    invalid: &dyn Fn(&str, String) -> StudyError,
) -> Result<()> {
    for (i, e) in list.iter().enumerate() {
        match e.split_once('=') {
            Some((k, _)) if !k.trim().is_empty() && !e.contains('\n') => {}
            _ => {
                return Err(invalid(
                    &format!("{key}[{i}]"),
                    format!("{e:?} is not of the form dotted.key=value"),
                ));
            }
        }
    }
    Ok(())
}

/// What `drying.seeds` may be, for its errors.
const SEEDS_ALLOWED: &str =
    "expected a list of seeds ([1, 2, 3]) or a range ({ first = 1, last = 10 })";

/// Why a `drying.seeds` value was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum SeedsError {
    #[error("{0} is not a non-negative integer; {allowed}", allowed = SEEDS_ALLOWED)]
    NotASeed(toml::Value),
    #[error("unknown key {0:?}; {allowed}", allowed = SEEDS_ALLOWED)]
    UnknownKey(String),
    #[error("range needs {0}; {allowed}", allowed = SEEDS_ALLOWED)]
    RangeNeeds(&'static str),
    #[error("range from {first} to {last} is empty")]
    EmptyRange { first: u64, last: u64 },
    #[error("{0} is neither; {allowed}", allowed = SEEDS_ALLOWED)]
    Neither(toml::Value),
    #[error("no seeds; {allowed}", allowed = SEEDS_ALLOWED)]
    Empty,
    #[error("lists a seed twice")]
    Twice,
}

/// Seeds: a list of non-negative integers, or `{ first = A, last = B }`.
fn seeds(v: &toml::Value) -> std::result::Result<Vec<u64>, SeedsError> {
    let seed = |v: &toml::Value| -> std::result::Result<u64, SeedsError> {
        match v.as_integer() {
            Some(i) if i >= 0 => Ok(i as u64),
            _ => Err(SeedsError::NotASeed(v.clone())),
        }
    };
    let out: Vec<u64> = match v {
        toml::Value::Array(a) => a.iter().map(seed).collect::<std::result::Result<_, _>>()?,
        toml::Value::Table(t) => {
            if let Some(k) = t.keys().find(|k| *k != "first" && *k != "last") {
                return Err(SeedsError::UnknownKey(k.clone()));
            }
            let get = |k: &'static str| t.get(k).ok_or(SeedsError::RangeNeeds(k));
            let (first, last) = (seed(get("first")?)?, seed(get("last")?)?);
            if first > last {
                return Err(SeedsError::EmptyRange { first, last });
            }
            (first..=last).collect()
        }
        other => return Err(SeedsError::Neither(other.clone())),
    };
    if out.is_empty() {
        return Err(SeedsError::Empty);
    }
    let mut sorted = out.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != out.len() {
        return Err(SeedsError::Twice);
    }
    Ok(out)
}

/// A sweep value as dem-consumer's `--sweep` gets it: strings verbatim
/// (to keep a spelling such as `1.6e4` in the output names), numbers and
/// bools in TOML's own spelling.
fn sweep_value(v: &toml::Value) -> Option<String> {
    let text = match v {
        toml::Value::String(s) => s.trim().to_string(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => toml::Value::Float(*f).to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        _ => return None,
    };
    (!text.is_empty() && !text.contains([',', '\n'])).then_some(text)
}

/// The absolute form of a path (the file must exist: it is being read).
pub fn absolute(path: &Path) -> Result<PathBuf> {
    std::path::absolute(path)
        .map(|p| normalise(&p))
        .map_err(|e| StudyError::io(path, e))
}

/// `a/./b/../c` → `a/c`, without touching the file system: the paths of a
/// plan should read as the user wrote them, not through resolved symlinks.
pub fn normalise(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges_and_lists() {
        let v: toml::Value =
            toml::from_str::<toml::Table>("s = { first = 3, last = 5 }").unwrap()["s"].clone();
        assert_eq!(seeds(&v).unwrap(), vec![3, 4, 5]);
        let v = toml::Value::Array(vec![toml::Value::Integer(2), toml::Value::Integer(2)]);
        assert!(seeds(&v).unwrap_err().to_string().contains("twice"));
        let v = toml::Value::String("1-3".into());
        assert!(seeds(&v).unwrap_err().to_string().contains("first = 1"));
    }

    #[test]
    fn sweep_values_keep_their_spelling() {
        assert_eq!(
            sweep_value(&toml::Value::String("1.6e4".into())).unwrap(),
            "1.6e4"
        );
        assert_eq!(
            sweep_value(&toml::Value::Float(16000.0)).unwrap(),
            "16000.0"
        );
        assert_eq!(sweep_value(&toml::Value::String("a,b".into())), None);
    }

    #[test]
    fn keys_of_parse_errors() {
        let text =
            "[output]\ndir = \"x\"\n\n[drying]\nscenes = [\n  \"a\",\n]\nregimes = [\"wet\"]\n";
        let at = text.find("wet").unwrap();
        assert_eq!(key_at(text, at).as_deref(), Some("drying.regimes"));
        assert_eq!(
            key_at(text, text.find("\"a\"").unwrap()).as_deref(),
            Some("drying.scenes")
        );
    }

    #[test]
    fn normalises_lexically() {
        assert_eq!(
            normalise(Path::new("/a/b/../c/./d")),
            PathBuf::from("/a/c/d")
        );
    }

    #[test]
    fn slurm_time_formats() {
        let mut s = SlurmSettings {
            cpus_per_task: 1,
            ..Default::default()
        };
        for ok in ["30", "1:00:00", "2-12:00", "UNLIMITED"] {
            s.time = Some(ok.into());
            assert!(check_slurm(&s).is_ok(), "{ok}");
        }
        s.time = Some("1h".into());
        assert_eq!(check_slurm(&s).unwrap_err().0, "time");
    }
}
