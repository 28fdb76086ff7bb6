//! Material sets of one run: the `--material` files, each with the `--set`
//! overrides, times the Cartesian product of the `--sweep` values.
//!
//! Naming: a set is named after its material (`name`, default the file
//! stem), followed by `-key=value` for each swept key, in the order the
//! sweeps were given: `stiff-alumina-bond.strength_pa=4e3`. Output files in
//! `--out-dir` are that name plus `.mcap` (characters other than
//! `A-Za-z0-9._=+-` replaced by `_`). Names must be unique.

use std::collections::BTreeSet;

use crate::error::DemError;
use crate::material::MaterialSource;

/// One `--sweep key=v1,v2,…`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub key: String,
    pub values: Vec<String>,
}

impl Sweep {
    pub fn parse(spec: &str) -> Result<Self, DemError> {
        let (key, values) = spec.split_once('=').ok_or_else(|| {
            DemError::Usage(format!("--sweep {spec:?} is not of the form key=v1,v2,…"))
        })?;
        let values: Vec<String> = values
            .split(',')
            .map(|v| v.trim().to_string())
            .filter(|v| !v.is_empty())
            .collect();
        if key.trim().is_empty() || values.is_empty() {
            return Err(DemError::Usage(format!(
                "--sweep {spec:?} needs a key and at least one value"
            )));
        }
        Ok(Self {
            key: key.trim().to_string(),
            values,
        })
    }
}

/// Expand bases × sweeps; every variant is validated (unknown keys and bad
/// types fail here, before any input is read).
pub fn expand(bases: &[MaterialSource], sweeps: &[Sweep]) -> Result<Vec<MaterialSource>, DemError> {
    let mut out: Vec<MaterialSource> = bases.to_vec();
    for s in sweeps {
        let mut next = Vec::with_capacity(out.len() * s.values.len());
        for base in &out {
            for v in &s.values {
                let mut m = base.clone();
                m.set_value(&s.key, v)?;
                m.name = format!("{}-{}={}", base.name, s.key, v);
                next.push(m);
            }
        }
        out = next;
    }
    let mut seen = BTreeSet::new();
    for m in &out {
        if !seen.insert(file_name(&m.name)) {
            return Err(DemError::Usage(format!(
                "two material sets are both named {:?}; give them distinct `name`s",
                m.name
            )));
        }
    }
    Ok(out)
}

/// Output file name of a set in `--out-dir`.
pub fn file_name(set_name: &str) -> String {
    let clean: String = set_name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{clean}.mcap")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_names_and_values() {
        let base =
            MaterialSource::parse("a", "x", include_str!("../../materials/stiff-alumina.toml"))
                .unwrap();
        let s = Sweep::parse("bond.strength_pa=4e3,8e3,1.6e4,2e4").unwrap();
        let sets = expand(&[base], &[s]).unwrap();
        let names: Vec<_> = sets.iter().map(|m| file_name(&m.name)).collect();
        assert_eq!(
            names,
            [
                "stiff-alumina-bond.strength_pa=4e3.mcap",
                "stiff-alumina-bond.strength_pa=8e3.mcap",
                "stiff-alumina-bond.strength_pa=1.6e4.mcap",
                "stiff-alumina-bond.strength_pa=2e4.mcap"
            ]
        );
        assert!(Sweep::parse("bond.strength_pa").is_err());
        let base = sets[0].clone();
        assert!(expand(&[base], &[Sweep::parse("bond.nope=1").unwrap()]).is_err());
    }
}
