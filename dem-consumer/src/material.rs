//! Material sets: what a TOML file may say (unknown keys are rejected), the
//! dotted-key override machinery shared by `--set` and `--sweep`, and the
//! validated, header-resolved parameters the mechanics run with.
//!
//! Conventions (docs/architecture.md): contact stiffnesses are *per ball* (PFC); two
//! equal balls in series give a contact stiffness `k/2`. Parallel-bond
//! stiffnesses are per unit area [N/m³] of a disc of radius `λR`.

use std::path::Path;

use serde::Deserialize;

use crate::error::{DemError, MaterialError};
use crate::law::{Bond, BondKeys, KeyError, LawInputs, non_negative, positive};

/// A material file as written. Every table is `deny_unknown_fields`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    /// Defaults to the file stem.
    pub name: Option<String>,
    /// Optional: if given it must equal the recording's radius.
    pub particle_radius_m: Option<f64>,
    pub density_kg_m3: f64,
    pub contact: ContactSpec,
    #[serde(default)]
    pub damping: DampingSpec,
    #[serde(default)]
    pub bond: BondSpec,
    #[serde(default)]
    pub relaxation: RelaxationSpec,
    #[serde(default)]
    pub outputs: OutputSpec,
    #[serde(default)]
    pub effects: EffectsSpec,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// Per-ball normal stiffness k_n [N/m] (contact: k_n/2 for equal balls).
    pub normal_stiffness_n_m: f64,
    /// Per-ball shear stiffness k_s [N/m].
    pub shear_stiffness_n_m: f64,
    /// Coulomb friction coefficient μ of unbonded (or broken) contacts.
    #[serde(default)]
    pub friction: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DampingKind {
    /// No damping at all (only for tests of conservative dynamics).
    None,
    /// Contact viscous damping `2ζ√(K m_i m_j/(m_i+m_j))` (the paper).
    Viscous,
    /// PFC local non-viscous damping `−α |F| sign(v)` per component.
    Local,
    /// Both of the above.
    Both,
}

impl DampingKind {
    pub fn viscous(self) -> bool {
        matches!(self, DampingKind::Viscous | DampingKind::Both)
    }
    pub fn local(self) -> bool {
        matches!(self, DampingKind::Local | DampingKind::Both)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DampingSpec {
    #[serde(default = "default_damping_kind")]
    pub kind: DampingKind,
    /// Critical damping ratio ζ of the contact dashpots.
    #[serde(default = "default_damping_ratio")]
    pub ratio: f64,
    /// Local damping coefficient α (PFC default 0.7).
    #[serde(default = "default_local_coefficient")]
    pub local_coefficient: f64,
}

fn default_damping_kind() -> DampingKind {
    DampingKind::Viscous
}
fn default_damping_ratio() -> f64 {
    0.7
}
fn default_local_coefficient() -> f64 {
    0.7
}

impl Default for DampingSpec {
    fn default() -> Self {
        Self {
            kind: default_damping_kind(),
            ratio: default_damping_ratio(),
            local_coefficient: default_local_coefficient(),
        }
    }
}

/// How the parallel bonds start (`bond.created`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BondCreation {
    /// Made in the touching lattice before any load, at zero force: every
    /// load the aggregate carries afterwards counts toward the bonds'
    /// strength.
    #[default]
    Unloaded,
    /// Made stress-free in the equilibrium of the first (saturated) frame,
    /// as PFC makes bonds in a packed, loaded state: only what changes
    /// afterwards counts toward their strength (see [`crate::bond_creation`]).
    /// Parallel bonds only.
    SaturatedEquilibrium,
}

/// Bond parameters: the law (`model`), how the bonds start, and the law's
/// own keys, which the law reads and validates (`crate::law`). A flat
/// table, so that a key the chosen law does not read is named in a clear
/// error.
#[derive(Debug, Clone, Deserialize)]
pub struct BondSpec {
    /// The bond law's `bond.model` value (`crate::law::MODELS`).
    #[serde(default = "default_bond_model")]
    pub model: String,
    #[serde(default)]
    pub created: BondCreation,
    #[serde(flatten)]
    pub keys: toml::Table,
}

fn default_bond_model() -> String {
    "none".into()
}

impl Default for BondSpec {
    fn default() -> Self {
        Self {
            model: default_bond_model(),
            created: BondCreation::default(),
            keys: toml::Table::new(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EngineKind {
    /// Damped explicit dynamic relaxation (the paper).
    #[default]
    Dynamic,
    /// Linear statics with an active set and break-and-resolve.
    Static,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RelaxationSpec {
    #[serde(default)]
    pub engine: EngineKind,
    /// Stop a frame when the mean unbalanced-force ratio falls below this.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Step cap per frame (the paper: 500).
    #[serde(default = "default_max_steps")]
    pub max_steps: u64,
    /// Evaluate the unbalanced-force ratio every this many steps.
    #[serde(default = "default_check_interval")]
    pub check_interval: u64,
    /// Fraction of the critical time step actually used.
    #[serde(default = "default_safety")]
    pub safety_factor: f64,
    /// Factor on every mass and moment of inertia (1 = physical masses).
    #[serde(default = "default_mass_scaling")]
    pub mass_scaling: f64,
    /// Dynamic engine: blend each frame's forces in from the previous
    /// frame's over this many steps (0 = at once, the paper).
    #[serde(default)]
    pub load_ramp_steps: u64,
}

fn default_tolerance() -> f64 {
    1e-4
}
fn default_max_steps() -> u64 {
    500
}
fn default_check_interval() -> u64 {
    10
}
fn default_safety() -> f64 {
    0.8
}
fn default_mass_scaling() -> f64 {
    1.0
}

impl Default for RelaxationSpec {
    fn default() -> Self {
        Self {
            engine: EngineKind::Dynamic,
            tolerance: default_tolerance(),
            max_steps: default_max_steps(),
            check_interval: default_check_interval(),
            safety_factor: default_safety(),
            mass_scaling: default_mass_scaling(),
            load_ramp_steps: 0,
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write a contact-force snapshot every this many frames (0 = never).
    #[serde(default)]
    pub snapshot_every_frames: u64,
    /// Write a snapshot of the last frame.
    #[serde(default)]
    pub snapshot_last: bool,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffectsSpec {
    /// Integrate particle rotation. Default: only when the bond model
    /// carries moments (parallel bonds).
    pub rotation: Option<bool>,
}

/// A validated material set, resolved against a recording header.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    pub particle_radius_m: f64,
    pub density_kg_m3: f64,
    pub normal_stiffness_n_m: f64,
    pub shear_stiffness_n_m: f64,
    pub friction: f64,
    pub damping_kind: DampingKind,
    pub damping_ratio: f64,
    pub local_damping: f64,
    /// The bond law with its parameters (SI).
    pub bond: Bond,
    pub bond_created: BondCreation,
    pub rotation: bool,
    pub tolerance: f64,
    pub max_steps: u64,
    pub check_interval: u64,
    pub safety_factor: f64,
    pub mass_scaling: f64,
    pub load_ramp_steps: u64,
    pub snapshot_every_frames: u64,
    pub snapshot_last: bool,
    pub engine: EngineKind,
}

/// A material file read and overridden, not yet resolved against a header.
#[derive(Debug, Clone)]
pub struct MaterialSource {
    /// Where it came from (for error messages).
    pub path: String,
    pub name: String,
    pub table: toml::Table,
}

impl MaterialSource {
    pub fn read(path: &Path) -> Result<Self, DemError> {
        let text = protocol::input::read_text(
            path,
            protocol::input::MAX_SETTINGS_FILE_BYTES,
            "material file",
        )
        .map_err(|e| DemError::Material {
            path: path.display().to_string(),
            reason: MaterialError::Read(e),
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "material".into());
        Self::parse(&path.display().to_string(), &stem, &text)
    }

    /// Parse TOML text; `default_name` is used when the file has no `name`.
    pub fn parse(path: &str, default_name: &str, text: &str) -> Result<Self, DemError> {
        let table: toml::Table = text.parse().map_err(|e| DemError::Material {
            path: path.into(),
            reason: MaterialError::Syntax(e),
        })?;
        let name = match table.get("name") {
            Some(toml::Value::String(s)) => s.clone(),
            Some(other) => {
                return Err(DemError::Material {
                    path: path.into(),
                    reason: MaterialError::NameNotAString(other.clone()),
                });
            }
            None => default_name.to_string(),
        };
        let src = Self {
            path: path.into(),
            name,
            table,
        };
        // Fail early on schema errors, before any recording is read.
        src.file()?;
        Ok(src)
    }

    /// Apply `dotted.key=value`; the value is read as a TOML value
    /// (number, bool, string…), or as a bare string if it is not one.
    pub fn set(&mut self, assignment: &str) -> Result<(), DemError> {
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| self.error(MaterialError::NotAnAssignment(assignment.into())))?;
        self.set_value(key.trim(), value.trim())
    }

    pub fn set_value(&mut self, key: &str, value: &str) -> Result<(), DemError> {
        let parsed: toml::Value = value
            .parse()
            .unwrap_or_else(|_| toml::Value::String(value.to_string()));
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(self.error(MaterialError::EmptyKeyPart(key.into())));
        }
        let mut table = &mut self.table;
        for part in &parts[..parts.len() - 1] {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = match entry {
                toml::Value::Table(t) => t,
                _ => {
                    return Err(DemError::Material {
                        path: self.path.clone(),
                        reason: MaterialError::NotATable {
                            key: key.into(),
                            part: part.to_string(),
                        },
                    });
                }
            };
        }
        table.insert(parts[parts.len() - 1].to_string(), parsed.clone());
        if key == "name"
            && let toml::Value::String(s) = parsed
        {
            self.name = s;
        }
        // Reject unknown keys and wrong types at once, naming the override.
        self.file().map_err(|e| {
            self.error(MaterialError::AfterOverride {
                key: key.into(),
                value: value.into(),
                source: Box::new(e),
            })
        })?;
        Ok(())
    }

    pub fn file(&self) -> Result<MaterialFile, DemError> {
        let f: MaterialFile = self
            .table
            .clone()
            .try_into()
            .map_err(|e| self.error(MaterialError::Schema(e)))?;
        if !crate::law::MODELS.contains(&f.bond.model.as_str()) {
            return Err(self.error(
                KeyError::UnknownModel {
                    model: f.bond.model.clone(),
                    known: crate::law::MODELS.join(", "),
                }
                .into(),
            ));
        }
        for key in f.bond.keys.keys() {
            crate::law::known_bond_key(key).map_err(|e| self.error(e.into()))?;
        }
        Ok(f)
    }

    fn error(&self, reason: MaterialError) -> DemError {
        DemError::Material {
            path: self.path.clone(),
            reason,
        }
    }

    /// Checks every value that does not depend on a recording (all but the
    /// particle radius's agreement with the header), so that a bad value
    /// is refused at set-up, naming the file and key.
    pub fn validate(&self) -> Result<(), DemError> {
        let f = self.file()?;
        // The file's own radius and a unit force scale stand in for the
        // recording's: they pass the checks that compare with it.
        let radius = match f.particle_radius_m {
            Some(r) => positive("particle_radius_m", r).map_err(|e| self.error(e.into()))?,
            None => 1.0,
        };
        resolve(&f, &self.name, &self.path, radius, 1.0).map(|_| ())
    }

    /// Validate and resolve against the recording's radius and force scale.
    pub fn resolve(&self, header_radius_m: f64, force_scale_n: f64) -> Result<Material, DemError> {
        resolve(
            &self.file()?,
            &self.name,
            &self.path,
            header_radius_m,
            force_scale_n,
        )
    }
}

fn resolve(
    f: &MaterialFile,
    name: &str,
    path: &str,
    header_radius_m: f64,
    force_scale_n: f64,
) -> Result<Material, DemError> {
    if let Some(r) = f.particle_radius_m {
        // Exact comparison up to round-off of a decimal literal.
        if (r - header_radius_m).abs() > 1e-9 * header_radius_m.abs() {
            return Err(DemError::Mismatch(format!(
                "material {name} ({path}) has particle_radius_m = {r:e} m but the recording has {header_radius_m:e} m"
            )));
        }
    }
    let checked = || -> Result<Material, MaterialError> {
        positive("density_kg_m3", f.density_kg_m3)?;
        positive(
            "contact.normal_stiffness_n_m",
            f.contact.normal_stiffness_n_m,
        )?;
        positive("contact.shear_stiffness_n_m", f.contact.shear_stiffness_n_m)?;
        non_negative("contact.friction", f.contact.friction)?;
        non_negative("damping.ratio", f.damping.ratio)?;
        let alpha = non_negative("damping.local_coefficient", f.damping.local_coefficient)?;
        if alpha >= 1.0 {
            return Err(KeyError::OutOfRange {
                key: "damping.local_coefficient".into(),
                value: alpha,
                allowed: "below 1",
            }
            .into());
        }
        let b = &f.bond;
        let bond = Bond::from_keys(
            &b.model,
            &BondKeys { table: &b.keys },
            &LawInputs {
                particle_radius_m: header_radius_m,
                force_scale_n,
            },
        )?;
        if b.created == BondCreation::SaturatedEquilibrium && !bond.carries_moments() {
            return Err(MaterialError::CreatedNeedsParallel);
        }
        let r = &f.relaxation;
        non_negative("relaxation.tolerance", r.tolerance)?;
        if r.max_steps == 0 {
            return Err(MaterialError::Zero("relaxation.max_steps"));
        }
        if r.check_interval == 0 {
            return Err(MaterialError::Zero("relaxation.check_interval"));
        }
        let safety = positive("relaxation.safety_factor", r.safety_factor)?;
        if safety > 1.0 {
            return Err(MaterialError::SafetyAboveOne(safety));
        }
        positive("relaxation.mass_scaling", r.mass_scaling)?;
        if r.load_ramp_steps > r.max_steps {
            return Err(MaterialError::RampLongerThanFrame {
                ramp: r.load_ramp_steps,
                max: r.max_steps,
            });
        }
        Ok(Material {
            name: name.to_string(),
            particle_radius_m: header_radius_m,
            density_kg_m3: f.density_kg_m3,
            normal_stiffness_n_m: f.contact.normal_stiffness_n_m,
            shear_stiffness_n_m: f.contact.shear_stiffness_n_m,
            friction: f.contact.friction,
            damping_kind: f.damping.kind,
            damping_ratio: f.damping.ratio,
            local_damping: alpha,
            bond,
            bond_created: b.created,
            rotation: f.effects.rotation.unwrap_or(bond.carries_moments()),
            tolerance: r.tolerance,
            max_steps: r.max_steps,
            check_interval: r.check_interval,
            safety_factor: safety,
            mass_scaling: r.mass_scaling,
            load_ramp_steps: r.load_ramp_steps,
            snapshot_every_frames: f.outputs.snapshot_every_frames,
            snapshot_last: f.outputs.snapshot_last,
            engine: r.engine,
        })
    };
    checked().map_err(|reason| DemError::Material {
        path: path.into(),
        reason,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALUMINA: &str = include_str!("../../materials/stiff-alumina.toml");
    const GEL: &str = include_str!("../../materials/soft-gel.toml");

    #[test]
    fn shipped_materials_resolve_to_the_paper_tables() {
        // Table 1.
        let m = MaterialSource::parse("a", "x", ALUMINA)
            .unwrap()
            .resolve(250e-9, 1e-7)
            .unwrap();
        assert_eq!(m.name, "stiff-alumina");
        assert_eq!(m.density_kg_m3, 3230.0);
        assert_eq!(m.normal_stiffness_n_m, 3e4);
        assert_eq!(m.friction, 0.5);
        assert_eq!(m.damping_ratio, 0.7);
        assert!(m.rotation);
        assert_eq!(
            m.bond,
            // black_box: `powi` folded at compile time can differ from the
            // run-time one in the last bit.
            Bond::Parallel(crate::law::parallel_bond::ParallelBond::new(
                std::hint::black_box(250e-9),
                0.5858,
                8e14,
                8e14,
                1.6e4,
                1.6e4
            ))
        );
        assert_eq!(m.max_steps, 500);
        // Table 4: strength = 2 × the recording's force scale.
        let g = MaterialSource::parse("g", "x", GEL)
            .unwrap()
            .resolve(250e-9, 3e-7)
            .unwrap();
        assert!(!g.rotation);
        match g.bond {
            Bond::Contact(cb) => {
                assert_eq!((cb.normal_strength_n, cb.shear_strength_n), (6e-7, 6e-7))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unknown_keys_and_mismatches_are_clear_errors() {
        let bad = format!("{ALUMINA}\nfoo = 1\n");
        let e = MaterialSource::parse("a", "x", &bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("foo"), "{e}");
        let e = MaterialSource::parse("a", "x", ALUMINA)
            .unwrap()
            .resolve(300e-9, 1e-7)
            .unwrap_err()
            .to_string();
        assert!(e.contains("particle_radius_m") && e.contains("3e-7"), "{e}");
        let mut s = MaterialSource::parse("a", "x", ALUMINA).unwrap();
        let e = s.set("bond.strenght_pa=3").unwrap_err().to_string();
        assert!(e.contains("strenght_pa"), "{e}");
        let mut s = MaterialSource::parse("a", "x", ALUMINA).unwrap();
        s.set("bond.model=none").unwrap();
        let e = s.resolve(250e-9, 1.0).unwrap_err().to_string();
        assert!(e.contains("not used by bond model none"), "{e}");
        let mut s = MaterialSource::parse("a", "x", ALUMINA).unwrap();
        s.set("relaxation.load_ramp_steps=501").unwrap();
        let e = s.resolve(250e-9, 1.0).unwrap_err().to_string();
        assert!(
            e.contains("load_ramp_steps = 501") && e.contains("max_steps = 500"),
            "{e}"
        );
    }

    #[test]
    fn overrides_replace_values() {
        let mut s = MaterialSource::parse("a", "x", ALUMINA).unwrap();
        s.set("bond.strength_pa=4e3").unwrap();
        s.set("relaxation.max_steps=1000").unwrap();
        s.set("damping.kind=both").unwrap();
        let m = s.resolve(250e-9, 1.0).unwrap();
        let pb = m.bond.parallel().expect("a parallel bond");
        assert_eq!((pb.normal_strength_pa, pb.shear_strength_pa), (4e3, 4e3));
        assert_eq!(m.max_steps, 1000);
        assert_eq!(m.damping_kind, DampingKind::Both);
    }
}
