//! Message types of a recording. Field names carry their SI unit where it is
//! not obvious (`time_s`, `force_n`, `rate_kg_s`).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::period::DryingPeriod;
use crate::status::{DryingStatus, LiquidRegime, RunStatus};

/// Semantic version of the wire vocabulary. A reader refuses an unknown major.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct ProtocolVersion {
    pub major: u16,
    pub minor: u16,
}

/// The version this build writes and the only major it reads.
pub const PROTOCOL_VERSION: ProtocolVersion = ProtocolVersion { major: 1, minor: 1 };

/// Identifier of the particle↔face incidence convention (see README,
/// "Numbering"): particles `(i,j,k)` at `2R·(i,j,k)`, index `i + Px·(j + Py·k)`,
/// pore cells and faces of the dual lattice numbered as documented there.
pub const INCIDENCE_CONVENTION: &str = "cubic-dual-v1";

/// First message of every recording: enough to rebuild the geometry and to
/// refuse a mismatch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RecordingHeader {
    pub protocol: ProtocolVersion,
    /// Name and version of the program that wrote the recording.
    pub producer: String,
    /// Always "SI".
    pub units: String,
    /// Particles along x, y, z.
    pub lattice: [u32; 3],
    pub particle_radius_m: f64,
    /// Throat length = lattice spacing = 2R.
    pub pore_length_m: f64,
    pub particle_count: u32,
    pub bond_count: u32,
    pub pore_node_count: u32,
    pub throat_count: u32,
    pub surface_throat_count: u32,
    pub incidence_convention: String,
    /// The scale `f` of Eq. 11: `F_p = f Σ S_j û_pj`.
    pub force_scale_n: f64,
    /// Liquid regime: "nonviscous", "immobile" or "viscous".
    pub regime: LiquidRegime,
    pub seed: u64,
    /// A full force keyframe is written at least every this many frames.
    pub keyframe_interval: u32,
    pub initial_liquid_mass_kg: f64,
    /// Complete scene (TOML) that produced the recording.
    pub scene_toml: String,
}

/// Per-particle capillary forces: all of them, or only those that changed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub enum ForceUpdate {
    /// Forces of every particle, index = particle id.
    Keyframe { force_n: Vec<[f64; 3]> },
    /// New forces of the listed particles; all others keep their last value.
    Sparse {
        particle: Vec<u32>,
        force_n: Vec<[f64; 3]>,
    },
}

/// One drying state handed to the mechanics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ForceFrame {
    /// 0, 1, 2, … without gaps.
    pub seq: u64,
    pub time_s: f64,
    /// Liquid volume / pore volume of the network, in [0, 1].
    pub saturation: f64,
    pub evaporation_rate_kg_s: f64,
    /// Evaporation rate over the rate of the fully saturated network.
    pub normalised_rate: f64,
    pub surface_wet_fraction: f64,
    pub period: DryingPeriod,
    pub forces: ForceUpdate,
}

/// Where the throats of the pore network are, sent once after the header
/// (topic `/pnm/throat_geometry`) so that viewers can draw them. One entry
/// per throat in every vector, index = throat id (the producer's throat
/// numbering, the same index as [`ThroatSaturations::saturation`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ThroatGeometry {
    /// Centre of the lattice face the throat passes through, in m.
    pub centre_m: Vec<[f64; 3]>,
    /// Direction of the throat: 0 = x, 1 = y, 2 = z (surface throats: 2).
    pub axis: Vec<u8>,
    pub radius_m: Vec<f64>,
    /// True for a surface throat (top face, joining a top cell to the
    /// boundary layer).
    pub surface: Vec<bool>,
}

impl ThroatGeometry {
    pub fn len(&self) -> usize {
        self.centre_m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.centre_m.is_empty()
    }
}

/// Saturation of every throat at one frame (topic `/pnm/throats`, bulk,
/// bincode): the full vector, index = throat id as in [`ThroatGeometry`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ThroatSaturations {
    /// The [`ForceFrame::seq`] this state belongs to.
    pub seq: u64,
    pub time_s: f64,
    /// Liquid volume / throat volume, in [0, 1].
    pub saturation: Vec<f32>,
}

/// Small per-frame drying record: the drying curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DryingStats {
    pub seq: u64,
    pub time_s: f64,
    pub saturation: f64,
    pub evaporation_rate_kg_s: f64,
    pub normalised_rate: f64,
    pub cluster_count: u32,
    /// Fraction of surface throats still holding liquid.
    pub surface_wet_fraction: f64,
    pub period: DryingPeriod,
    /// Emptying events since the start.
    pub events: u64,
}

/// Last message of a drying recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DryingEnd {
    pub frames: u64,
    pub events: u64,
    pub time_s: f64,
    pub final_saturation: f64,
    pub vapour_solves: u64,
    pub initial_liquid_mass_kg: f64,
    pub evaporated_mass_kg: f64,
    pub wall_time_s: f64,
    /// Work and time of each drying-side effect (vapour solve, cluster
    /// labelling, …); disabled effects appear with zero work.
    pub effects: Vec<EffectCounter>,
    /// "dry" when the network dried out; otherwise why the run stopped.
    pub status: DryingStatus,
}

/// How a bond failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CrackKind {
    /// Tensile failure.
    Normal,
    Shear,
}

/// One broken bond.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BondBreak {
    pub bond: u32,
    pub particles: [u32; 2],
    pub kind: CrackKind,
    pub frame_seq: u64,
    pub time_s: f64,
    pub saturation: f64,
    pub period: DryingPeriod,
    /// DEM step within the frame's relaxation at which it broke.
    pub step_in_frame: u64,
    /// Bond centre at break.
    pub position_m: [f64; 3],
    /// Peak tensile stress (parallel bond) or tensile force / bond area
    /// (contact bond) at break; positive = tension.
    pub normal_stress_pa: f64,
    pub shear_stress_pa: f64,
}

/// Outcome of relaxing one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EquilibriumReport {
    pub frame_seq: u64,
    pub time_s: f64,
    pub saturation: f64,
    pub steps: u64,
    /// How close to equilibrium the frame was left, in the measure of the
    /// engine that relaxed it: `{"unbalanced_ratio": x}` (dynamic) or
    /// `{"residual": x}` (static). Nested, not flattened, so that the
    /// report stays encodable by both codecs.
    pub balance: Balance,
    pub converged: bool,
    pub kinetic_energy_j: f64,
    pub max_displacement_m: f64,
    pub bonds_broken: u32,
}

/// A frame's distance from equilibrium. The two engines measure different
/// things, so each has its own key in the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub enum Balance {
    /// Dynamic engine: mean unbalanced force / mean contact force reached
    /// (the paper's convergence measure).
    #[serde(rename = "unbalanced_ratio")]
    UnbalancedRatio(f64),
    /// Static engine: relative residual `‖K u − F‖ / max ‖F‖` of the
    /// solution (net generalised force, moments divided by R, over the
    /// largest applied load of the run so far).
    #[serde(rename = "residual")]
    Residual(f64),
}

impl Balance {
    /// The measure's value, whichever it is.
    pub fn value(self) -> f64 {
        match self {
            Balance::UnbalancedRatio(v) | Balance::Residual(v) => v,
        }
    }

    /// The measure's key in the report.
    pub fn key(self) -> &'static str {
        match self {
            Balance::UnbalancedRatio(_) => "unbalanced_ratio",
            Balance::Residual(_) => "residual",
        }
    }
}

/// Bond forces of the whole lattice at one frame (bulk, bincode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ContactForceSnapshot {
    pub frame_seq: u64,
    pub time_s: f64,
    /// Normal force per bond id, positive = compression.
    pub normal_force_n: Vec<f64>,
    /// Magnitude of the shear force per bond id.
    pub shear_force_n: Vec<f64>,
    pub broken: Vec<bool>,
    /// Displacement of every particle since the start.
    pub displacement_m: Vec<[f64; 3]>,
}

/// Cracks by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct CrackCounts {
    pub normal: u64,
    pub shear: u64,
}

impl CrackCounts {
    pub fn total(&self) -> u64 {
        self.normal + self.shear
    }

    pub fn add(&mut self, kind: CrackKind) {
        match kind {
            CrackKind::Normal => self.normal += 1,
            CrackKind::Shear => self.shear += 1,
        }
    }
}

/// Running crack totals after each frame, for plotting over time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FrameCrackCounts {
    pub frame_seq: u64,
    pub time_s: f64,
    pub saturation: f64,
    pub normal: u64,
    pub shear: u64,
    pub total: u64,
}

/// Work done by one effect (a physics model or an output) during a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EffectCounter {
    pub name: String,
    pub enabled: bool,
    /// Model-specific unit of work (bond-steps, particle-steps, messages…).
    pub work: u64,
    pub time_s: f64,
}

/// Last message of a mechanics run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RunSummary {
    pub material: String,
    pub bonds_total: u64,
    pub cracks_normal: u64,
    pub cracks_shear: u64,
    pub first_period: CrackCounts,
    pub second_period: CrackCounts,
    pub broken_fraction: f64,
    pub frames: u64,
    pub dem_steps_total: u64,
    pub time_step_s: f64,
    /// Factor by which masses were scaled (1 = none).
    pub mass_scaling: f64,
    pub wall_time_s: f64,
    pub effects: Vec<EffectCounter>,
    /// "complete", or why the run stopped early.
    pub status: RunStatus,
}
