//! The drying scene: everything a run needs, read from TOML with unknown
//! keys refused, overridable key by key from the command line, and checked
//! in full before any work starts.
//!
//! The complete commented default lives in `default-scene.toml` next to
//! `Cargo.toml`; a test keeps it equal to [`Scene::default`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// The checked-in default scene, printed by `--print-default-scene`.
pub const DEFAULT_SCENE_TOML: &str = include_str!("../default-scene.toml");

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    pub lattice: Lattice,
    pub network: Network,
    pub boundary_layer: BoundaryLayer,
    pub air: Air,
    pub water: Water,
    pub liquid: Liquid,
    pub vapour: Vapour,
    pub forces: Forces,
    pub frames: Frames,
    pub output: Output,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Lattice {
    /// Particles along x, y, z (z up; the top face evaporates).
    pub particles: [u32; 3],
    /// Particle radius R \[m\]; lattice spacing = throat length L = 2R.
    pub particle_radius_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Network {
    pub seed: u64,
    pub throat_radius_mean_m: f64,
    pub throat_radius_std_m: f64,
    /// Draws outside mean ± this many standard deviations are redrawn.
    pub throat_radius_truncation_sigmas: f64,
    /// One radius \[m\] per line in throat order, replacing the random draw.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radii_file: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoundaryLayer {
    /// Distance b \[m\] from the outer ends of the surface throats to the
    /// plane held at the far-field vapour pressure.
    pub thickness_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Air {
    pub gas_pressure_pa: f64,
    pub temperature_k: f64,
    /// Far-field relative humidity p_v,∞ / p_v*, in [0, 1).
    pub relative_humidity: f64,
    /// Far-field vapour pressure \[Pa\]; if set, `relative_humidity` must be 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub far_field_vapour_pressure_pa: Option<f64>,
    /// Binary diffusivity δ of water vapour in air [m²/s].
    pub vapour_diffusivity_m2_s: f64,
    pub vapour_molar_mass_kg_mol: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Water {
    /// Saturation vapour pressure p_v* at the scene temperature \[Pa\].
    pub saturation_vapour_pressure_pa: f64,
    pub density_kg_m3: f64,
    pub surface_tension_n_m: f64,
    /// Used by the viscous regime only; validated for every scene.
    pub kinematic_viscosity_m2_s: f64,
}

/// The liquid regime (`liquid.regime`): the protocol's closed set, so the
/// header carries exactly what the scene says.
pub use protocol::LiquidRegime as RegimeKind;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Liquid {
    pub regime: RegimeKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// `Cholesky` below [`SolverKind::AUTO_LOCAL_MIN_THROATS`] throats,
    /// `Local` from there on (where it is the faster of the two); always
    /// `Cholesky` in the viscous regime, which cannot apply the local
    /// solver's total-flux correction.
    Auto,
    /// Sparse Cholesky (faer), bordered between refactorisations.
    Cholesky,
    /// Sparse Cholesky refactorised at every solve on one cached pattern.
    CholeskyRefactor,
    /// Jacobi-preconditioned conjugate gradients warm-started from the last field.
    Cg,
    /// Approximate: residual push relaxation local to each change, the
    /// residual kept across events (`vapour.local_correction_tolerance`).
    Local,
}

impl SolverKind {
    /// Network size \[throats\] from which `Auto` picks the local solver:
    /// the measured crossover of their CPU times at the default tolerance
    /// (README, "Benchmark").
    pub const AUTO_LOCAL_MIN_THROATS: usize = 80_000;

    /// The solver that runs on a network of `throats` throats.
    pub fn resolve(self, throats: usize, regime: RegimeKind) -> SolverKind {
        match self {
            SolverKind::Auto
                if throats >= Self::AUTO_LOCAL_MIN_THROATS && regime != RegimeKind::Viscous =>
            {
                SolverKind::Local
            }
            SolverKind::Auto => SolverKind::Cholesky,
            other => other,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vapour {
    pub solver: SolverKind,
    /// Cholesky: at most this many nodes are bordered onto a factor before
    /// it is rebuilt (the solver rebuilds earlier, after 8·√unknowns);
    /// 0 = refactorise at every solve.
    pub max_bordered_nodes: u32,
    /// CG: stop at ‖r‖ ≤ tolerance · ‖b‖.
    pub cg_tolerance: f64,
    /// Local: after every solve every unknown's residual is at most this
    /// × its diagonal × u∞, i.e. no node's pending correction exceeds this
    /// fraction of the far-field potential.
    pub local_correction_tolerance: f64,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Forces {
    /// f of Eq. 11 \[N\]; absent = (2σ/r̄)·L².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale_n: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FramePolicyKind {
    EveryEvent,
    DeltaSaturation,
    ForceChange,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Frames {
    pub policy: FramePolicyKind,
    /// `delta_saturation`: emit once saturation fell by this much since the last frame.
    pub delta_saturation: f64,
    /// `force_change`: emit once some particle force moved by more than this \[N\].
    pub force_change_n: f64,
    /// A full keyframe at frame 0 and every this many frames.
    pub keyframe_interval: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Write `/pnm/forces`; false = no force is ever computed.
    pub forces: bool,
    /// Write `/pnm/stats` (the drying curve).
    pub stats: bool,
    /// Write `/pnm/throat_geometry` once and `/pnm/throats` (every throat's
    /// saturation) with each frame, for 3-D views; off by default because
    /// it is the bulkiest topic (4 bytes per throat per frame).
    pub throats: bool,
}

impl Default for Lattice {
    fn default() -> Self {
        Self {
            particles: [5, 5, 10],
            particle_radius_m: 250e-9,
        }
    }
}

impl Default for Network {
    fn default() -> Self {
        Self {
            seed: 1,
            throat_radius_mean_m: 103e-9,
            throat_radius_std_m: 1e-9,
            throat_radius_truncation_sigmas: 3.0,
            radii_file: None,
        }
    }
}

impl Default for BoundaryLayer {
    fn default() -> Self {
        Self { thickness_m: 5e-6 }
    }
}

impl Default for Air {
    fn default() -> Self {
        Self {
            gas_pressure_pa: 101_325.0,
            temperature_k: 293.15,
            relative_humidity: 0.0,
            far_field_vapour_pressure_pa: None,
            vapour_diffusivity_m2_s: 2.55e-5,
            vapour_molar_mass_kg_mol: 0.018_015,
        }
    }
}

impl Default for Water {
    fn default() -> Self {
        Self {
            saturation_vapour_pressure_pa: 2339.0,
            density_kg_m3: 998.2,
            surface_tension_n_m: 0.072_75,
            kinematic_viscosity_m2_s: 1.004e-6,
        }
    }
}

impl Default for Liquid {
    fn default() -> Self {
        Self {
            regime: RegimeKind::Nonviscous,
        }
    }
}

impl Default for Vapour {
    fn default() -> Self {
        Self {
            solver: SolverKind::Auto,
            max_bordered_nodes: 4096,
            cg_tolerance: 1e-12,
            local_correction_tolerance: 1e-5,
        }
    }
}

impl Default for Frames {
    fn default() -> Self {
        Self {
            policy: FramePolicyKind::DeltaSaturation,
            delta_saturation: 0.01,
            force_change_n: 1e-8,
            keyframe_interval: 50,
        }
    }
}

impl Default for Output {
    fn default() -> Self {
        Self {
            forces: true,
            stats: true,
            throats: false,
        }
    }
}

/// Universal gas constant [J/(mol·K)].
pub const GAS_CONSTANT_J_MOL_K: f64 = 8.314_462_618;

/// Memory a drying run needs per particle, at least: 1.1 KiB was the
/// peak resident size per particle of a 30×30×60 run in its first seconds
/// (a 20×20×40 run ends at 9 KiB per particle), so a lattice refused for
/// this figure could never have run.
pub const MIN_BYTES_PER_PARTICLE: u64 = 1024;

impl Scene {
    /// Refuses a lattice whose run could not fit in the memory this process
    /// may use ([`protocol::input::memory_limit`]), naming the need and the
    /// limit, before anything is allocated.
    pub fn check_memory(&self) -> Result<(), Error> {
        let particles: u64 = self
            .lattice
            .particles
            .iter()
            .map(|&p| u64::from(p))
            .product();
        let need = particles.saturating_mul(MIN_BYTES_PER_PARTICLE);
        let what = format!("a drying run of {particles} particles");
        protocol::input::check_memory(need, &what).map_err(|reason| Error::InvalidValue {
            key: "lattice.particles".into(),
            value: format!("{:?}", self.lattice.particles),
            allowed: format!("a lattice that fits in memory: {reason}"),
        })
    }

    /// Throat length = lattice spacing L = 2R \[m\].
    pub fn pore_length_m(&self) -> f64 {
        2.0 * self.lattice.particle_radius_m
    }

    pub fn far_field_vapour_pressure_pa(&self) -> f64 {
        self.air
            .far_field_vapour_pressure_pa
            .unwrap_or(self.air.relative_humidity * self.water.saturation_vapour_pressure_pa)
    }

    /// Default force scale: the capillary pressure 2σ/r̄ of a mean throat
    /// acting on one lattice face of area L². With the paper's water and
    /// r̄ = 103 nm, L = 500 nm this is 0.353 µN, the net particle force the
    /// paper quotes.
    pub fn default_force_scale_n(&self, mean_radius_m: f64) -> f64 {
        let l = self.pore_length_m();
        2.0 * self.water.surface_tension_n_m / mean_radius_m * l * l
    }

    /// The effective scene as TOML (what the header records).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# scene not serialisable: {e}\n"))
    }

    /// Parses scene TOML; `origin` names the source in error messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, Error> {
        toml::from_str(text).map_err(|e| Error::Scene {
            origin: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// Reads a scene file (or the default when `path` is `None`), applies
    /// `key=value` overrides, resolves a relative `network.radii_file`
    /// against the scene file's directory, and validates the result.
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Self, Error> {
        let (text, origin) = match path {
            Some(p) => (
                protocol::input::read_text(
                    p,
                    protocol::input::MAX_SETTINGS_FILE_BYTES,
                    "scene file",
                )
                .map_err(|source| Error::Io {
                    path: p.display().to_string(),
                    source,
                })?,
                p.display().to_string(),
            ),
            None => (
                DEFAULT_SCENE_TOML.to_string(),
                "<default scene>".to_string(),
            ),
        };
        let mut table: toml::Table = toml::from_str(&text).map_err(|e| Error::Scene {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        // The file itself must be a valid scene before overrides touch it, so
        // an error names the file and line rather than the merged result.
        let from_file = Self::from_toml_str(&text, &origin)?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let mut scene: Scene = if overrides.is_empty() {
            from_file.clone()
        } else {
            let merged = toml::to_string(&table).map_err(|e| Error::Scene {
                origin: "--set".into(),
                message: e.to_string(),
            })?;
            toml::from_str(&merged).map_err(|e| Error::Scene {
                origin: format!("{origin} after --set {}", overrides.join(" --set ")),
                message: e.to_string(),
            })?
        };
        // A path written in a scene file is relative to that file; one given
        // with --set is relative to the working directory.
        if let (Some(file), Some(p)) = (scene.network.radii_file.as_mut(), path)
            && from_file.network.radii_file.as_ref() == Some(file)
        {
            let fp = Path::new(file.as_str());
            if fp.is_relative()
                && let Some(dir) = p.parent()
            {
                *file = dir.join(fp).display().to_string();
            }
        }
        check_array_lengths(&table, &scene)?;
        scene.validate()?;
        scene.check_files()?;
        Ok(scene)
    }

    /// Reads the files a scene names (the radii file) and refuses bad
    /// content, so a command line fails before it opens its output.
    pub fn check_files(&self) -> Result<(), Error> {
        if let Some(path) = &self.network.radii_file {
            let count = crate::network::throat_count(self.lattice.particles);
            crate::network::read_radii(path, count, self.lattice.particle_radius_m)?;
        }
        Ok(())
    }

    /// Every dotted key a scene may contain (optional ones included).
    pub fn known_keys() -> Vec<String> {
        let mut full = Scene::default();
        full.network.radii_file = Some(String::new());
        full.air.far_field_vapour_pressure_pa = Some(0.0);
        full.forces.scale_n = Some(1.0);
        let table: toml::Table = toml::from_str(&full.to_toml()).unwrap_or_default();
        let mut keys = Vec::new();
        flatten_keys(&table, "", &mut keys);
        keys.sort();
        keys
    }

    /// Refuses every value outside its physical or numerical range, naming
    /// the key and the allowed range. Runs before any work.
    // `!(x > 0.0)` rather than `x <= 0.0` throughout: NaN must fail every check.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |key: &str, value: String, allowed: String| {
            Err(Error::InvalidValue {
                key: key.to_string(),
                value,
                allowed,
            })
        };
        for (axis, &p) in self.lattice.particles.iter().enumerate() {
            if !(2..=4096).contains(&p) {
                return bad(
                    &format!("lattice.particles[{axis}]"),
                    p.to_string(),
                    "an integer in 2..=4096 (at least one pore cell per axis)".into(),
                );
            }
        }
        let [px, py, pz] = self.lattice.particles.map(u64::from);
        if px * py * pz > 50_000_000 {
            return bad(
                "lattice.particles",
                format!("{:?}", self.lattice.particles),
                "at most 5·10⁷ particles in total".into(),
            );
        }
        positive("lattice.particle_radius_m", self.lattice.particle_radius_m)?;
        let r_max = self.lattice.particle_radius_m;
        let mean = self.network.throat_radius_mean_m;
        let std = self.network.throat_radius_std_m;
        let k = self.network.throat_radius_truncation_sigmas;
        if self.network.radii_file.is_none() {
            positive("network.throat_radius_mean_m", mean)?;
            if !(std >= 0.0 && std.is_finite()) {
                return bad(
                    "network.throat_radius_std_m",
                    std.to_string(),
                    "a finite value ≥ 0".into(),
                );
            }
            if !(k >= 0.1 && k.is_finite()) {
                return bad(
                    "network.throat_radius_truncation_sigmas",
                    k.to_string(),
                    "a finite value ≥ 0.1".into(),
                );
            }
            if !(mean - k * std > 0.0) {
                return bad(
                    "network.throat_radius_std_m",
                    std.to_string(),
                    format!(
                        "0 ≤ std < mean/{k} = {:e} m, so that the smallest radius kept, mean − {k}·std, is positive",
                        mean / k
                    ),
                );
            }
            if !(mean + k * std <= r_max) {
                return bad(
                    "network.throat_radius_mean_m",
                    mean.to_string(),
                    format!(
                        "mean + {k}·std ≤ R = {r_max:e} m (a throat cannot be wider than the lattice face it passes through)"
                    ),
                );
            }
        }
        positive(
            "boundary_layer.thickness_m",
            self.boundary_layer.thickness_m,
        )?;
        let l = self.pore_length_m();
        if self.boundary_layer.thickness_m / l > 10_000.0 {
            return bad(
                "boundary_layer.thickness_m",
                self.boundary_layer.thickness_m.to_string(),
                format!("at most 10⁴ lattice spacings ({:e} m)", 1e4 * l),
            );
        }
        for (key, v, range) in [
            (
                "air.gas_pressure_pa",
                self.air.gas_pressure_pa,
                GAS_PRESSURE_PA,
            ),
            ("air.temperature_k", self.air.temperature_k, TEMPERATURE_K),
            (
                "air.vapour_diffusivity_m2_s",
                self.air.vapour_diffusivity_m2_s,
                VAPOUR_DIFFUSIVITY_M2_S,
            ),
            (
                "air.vapour_molar_mass_kg_mol",
                self.air.vapour_molar_mass_kg_mol,
                MOLAR_MASS_KG_MOL,
            ),
            (
                "water.saturation_vapour_pressure_pa",
                self.water.saturation_vapour_pressure_pa,
                SATURATION_VAPOUR_PRESSURE_PA,
            ),
            (
                "water.density_kg_m3",
                self.water.density_kg_m3,
                DENSITY_KG_M3,
            ),
            (
                "water.surface_tension_n_m",
                self.water.surface_tension_n_m,
                SURFACE_TENSION_N_M,
            ),
            (
                "water.kinematic_viscosity_m2_s",
                self.water.kinematic_viscosity_m2_s,
                KINEMATIC_VISCOSITY_M2_S,
            ),
        ] {
            within(key, v, &range)?;
        }
        let p_sat = self.water.saturation_vapour_pressure_pa;
        let p_g = self.air.gas_pressure_pa;
        if !(p_sat < p_g) {
            return bad(
                "water.saturation_vapour_pressure_pa",
                p_sat.to_string(),
                format!(
                    "0 < p_v* < air.gas_pressure_pa = {p_g} Pa (at p_v* ≥ p_g the water boils)"
                ),
            );
        }
        let rh = self.air.relative_humidity;
        if !(rh >= 0.0 && rh.is_finite()) {
            return bad("air.relative_humidity", rh.to_string(), "0 ≤ RH < 1".into());
        }
        if let Some(pv) = self.air.far_field_vapour_pressure_pa {
            if rh != 0.0 {
                return bad(
                    "air.far_field_vapour_pressure_pa",
                    pv.to_string(),
                    "unset, when air.relative_humidity is set (give one of the two)".into(),
                );
            }
            if !(pv >= 0.0 && pv.is_finite()) {
                return bad(
                    "air.far_field_vapour_pressure_pa",
                    pv.to_string(),
                    format!("0 ≤ p_v,∞ < p_v* = {p_sat} Pa"),
                );
            }
            if pv >= p_sat {
                return Err(Error::NoDrying {
                    key: "air.far_field_vapour_pressure_pa".into(),
                    far_field_pa: pv,
                    saturation_pa: p_sat,
                });
            }
        } else if rh >= 1.0 {
            return Err(Error::NoDrying {
                key: "air.relative_humidity".into(),
                far_field_pa: rh * p_sat,
                saturation_pa: p_sat,
            });
        }
        if !(self.vapour.cg_tolerance > 0.0 && self.vapour.cg_tolerance <= 1e-3) {
            return bad(
                "vapour.cg_tolerance",
                self.vapour.cg_tolerance.to_string(),
                "0 < tolerance ≤ 1e-3".into(),
            );
        }
        let lt = self.vapour.local_correction_tolerance;
        if !(1e-12..=1e-2).contains(&lt) {
            return bad(
                "vapour.local_correction_tolerance",
                lt.to_string(),
                "1e-12 ≤ tolerance ≤ 1e-2 (pending correction relative to u∞; below 1e-12 the residual updates are at round-off)".into(),
            );
        }
        if self.vapour.max_bordered_nodes > 65_536 {
            return bad(
                "vapour.max_bordered_nodes",
                self.vapour.max_bordered_nodes.to_string(),
                "0..=65536".into(),
            );
        }
        if let Some(f) = self.forces.scale_n {
            positive("forces.scale_n", f)?;
        }
        let d = self.frames.delta_saturation;
        if !(d > 0.0 && d <= 1.0) {
            return bad(
                "frames.delta_saturation",
                d.to_string(),
                "0 < ΔS ≤ 1".into(),
            );
        }
        positive("frames.force_change_n", self.frames.force_change_n)?;
        if self.frames.keyframe_interval == 0 {
            return bad(
                "frames.keyframe_interval",
                "0".into(),
                "an integer ≥ 1".into(),
            );
        }
        if self.frames.policy == FramePolicyKind::ForceChange && !self.output.forces {
            return bad(
                "frames.policy",
                "\"force_change\"".into(),
                "\"every_event\" or \"delta_saturation\" when output.forces = false (no force is computed)".into(),
            );
        }
        Ok(())
    }
}

/// Range of every positive physical quantity of a scene \[SI\]: far wider
/// than any drying (the defaults lie within 10⁻⁸..10⁵), narrow enough that
/// the products and quotients of a few of them stay finite and non-zero in
/// a double (`lattice.particle_radius_m = 1e300` gave NaN rates,
/// `forces.scale_n = 1e308` infinite forces).
const MAGNITUDE: std::ops::RangeInclusive<f64> = 1e-30..=1e30;

/// The physical range of a scene quantity: `lo..=hi` in `unit`, and why.
struct PhysicalRange {
    lo: f64,
    hi: f64,
    unit: &'static str,
    why: &'static str,
}

/// From a rough vacuum (freeze drying runs at ~10 Pa) to 1000 bar; far
/// above, `ln((p_g − p_v,∞)/(p_g − p_v*))` of the vapour potential rounds
/// to 0 in a double (`1e30` stalled with "evaporates 0 kg/s").
const GAS_PRESSURE_PA: PhysicalRange = PhysicalRange {
    lo: 1.0,
    hi: 1e8,
    unit: "Pa",
    why: "from a rough vacuum to 1000 bar",
};
const TEMPERATURE_K: PhysicalRange = PhysicalRange {
    lo: 150.0,
    hi: 650.0,
    unit: "K",
    why: "a liquid that evaporates: −123 °C to about water's critical point, 647 K",
};
/// Gas diffusivities are ~10⁻⁵ m²/s at 1 bar and scale as 1/p_g.
const VAPOUR_DIFFUSIVITY_M2_S: PhysicalRange = PhysicalRange {
    lo: 1e-9,
    hi: 10.0,
    unit: "m²/s",
    why: "a gas-phase diffusivity, ~2.5e-5 m²/s at 1 bar, ∝ 1/p_g",
};
const MOLAR_MASS_KG_MOL: PhysicalRange = PhysicalRange {
    lo: 1e-3,
    hi: 1.0,
    unit: "kg/mol",
    why: "hydrogen 0.002 to heavy organic solvents; water 0.018",
};
/// Below 1 mPa `p_v*/p_g` nears the double's resolution and the
/// potential rounds to 0; water's critical pressure is 22 MPa.
const SATURATION_VAPOUR_PRESSURE_PA: PhysicalRange = PhysicalRange {
    lo: 1e-3,
    hi: 2.3e7,
    unit: "Pa",
    why: "water: 611 Pa at 0 °C, 22 MPa at its critical point",
};
const DENSITY_KG_M3: PhysicalRange = PhysicalRange {
    lo: 50.0,
    hi: 25_000.0,
    unit: "kg/m³",
    why: "a liquid: liquid hydrogen 71, mercury 13 534; water 998",
};
const SURFACE_TENSION_N_M: PhysicalRange = PhysicalRange {
    lo: 1e-4,
    hi: 1.0,
    unit: "N/m",
    why: "a liquid: liquid helium 3.5e-4, mercury 0.49; water 0.073",
};
/// Wider than any liquid: the viscous regime's limits (ν → 0 is the
/// nonviscous regime, ν → ∞ the immobile one) are run at 10⁻⁶ and 10⁶ ×
/// water's ν.
const KINEMATIC_VISCOSITY_M2_S: PhysicalRange = PhysicalRange {
    lo: 1e-13,
    hi: 1e3,
    unit: "m²/s",
    why: "liquids span 1.1e-7 (mercury) to ~1e-2 (honey); beyond, to 1e-6 and 1e6 × water, \
          the regime's nonviscous and immobile limits",
};

/// Refuses a value outside its physical range (NaN included), naming the
/// key, the value, the range and why.
fn within(key: &str, v: f64, r: &PhysicalRange) -> Result<(), Error> {
    if (r.lo..=r.hi).contains(&v) {
        return Ok(());
    }
    Err(Error::InvalidValue {
        key: key.to_string(),
        value: short(v),
        allowed: format!(
            "a finite value > 0 within {}..={} {} ({})",
            short(r.lo),
            short(r.hi),
            r.unit,
            r.why
        ),
    })
}

/// A number as written in a scene: `1e30`, not 31 digits.
fn short(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

fn positive(key: &str, v: f64) -> Result<(), Error> {
    if MAGNITUDE.contains(&v) {
        Ok(())
    } else {
        Err(Error::InvalidValue {
            key: key.to_string(),
            // 1e300 printed in full is 301 digits.
            value: short(v),
            allowed: format!(
                "a finite value > 0, within {:e}..={:e}",
                MAGNITUDE.start(),
                MAGNITUDE.end()
            ),
        })
    }
}

/// Refuses an array in the scene's TOML (`table`) whose length differs
/// from what the scene took from it (`lattice.particles = [5, 5, 10, 7]`
/// would otherwise lose its fourth element silently).
fn check_array_lengths(table: &toml::Table, scene: &Scene) -> Result<(), Error> {
    let taken = toml::Table::try_from(scene).map_err(|e| Error::Scene {
        origin: "<effective scene>".into(),
        message: e.to_string(),
    })?;
    check_arrays_in(table, &taken, "")
}

fn check_arrays_in(given: &toml::Table, taken: &toml::Table, prefix: &str) -> Result<(), Error> {
    for (k, v) in given {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (v, taken.get(k)) {
            (toml::Value::Table(g), Some(toml::Value::Table(t))) => check_arrays_in(g, t, &key)?,
            (toml::Value::Array(g), Some(toml::Value::Array(t))) if g.len() != t.len() => {
                return Err(Error::InvalidValue {
                    key,
                    value: v.to_string(),
                    allowed: format!("an array of exactly {} elements", t.len()),
                });
            }
            _ => {}
        }
    }
    Ok(())
}

fn flatten_keys(table: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => flatten_keys(t, &key, out),
            _ => out.push(key),
        }
    }
}

/// Applies one `dotted.key=value` override. The value is read as a TOML
/// value (`3`, `2.5e-7`, `[5,5,10]`, `"immobile"`) and, failing that, as a
/// bare string (`immobile`). Only keys a scene knows are accepted.
pub fn apply_override(table: &mut toml::Table, spec: &str) -> Result<(), Error> {
    let Some((key, raw)) = spec.split_once('=') else {
        return Err(Error::Override {
            spec: spec.to_string(),
            message: "expected dotted.key=value".into(),
        });
    };
    let key = key.trim();
    let raw = raw.trim();
    let known = Scene::known_keys();
    if !known.iter().any(|k| k == key) {
        return Err(Error::UnknownKey {
            key: key.to_string(),
            known: known.join(", "),
        });
    }
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    for (i, part) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = cur
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(Error::Override {
                    spec: spec.to_string(),
                    message: format!("{} is not a table", parts[..=i].join(".")),
                });
            }
        };
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
