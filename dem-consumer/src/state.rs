//! The mechanical state, structure-of-arrays: particles by index, bonds by
//! direction and slot (slot = lower particle, upper = slot + stride; see
//! [`crate::lattice`]). All arrays are allocated once at full length, also
//! those of disabled effects, so that the kernels can be split into equal
//! chunks without special cases; a disabled effect's arrays are never read
//! or written (its code path is compiled out).

use crate::lattice::Lattice;
use crate::vec3::V3;

#[derive(Debug, Clone)]
pub struct Particles {
    /// Displacement from the reference lattice position \[m\]. Storing
    /// displacements, not positions, keeps full precision for the tiny
    /// (≪ R) deformations of a stiff aggregate.
    pub displacement_m: Vec<V3>,
    /// Velocity (leapfrog: at the half step) [m/s].
    pub velocity_m_s: Vec<V3>,
    /// Angular velocity [rad/s]; stays zero unless rotation is integrated.
    pub angular_velocity_rad_s: Vec<V3>,
    /// Capillary force of the current frame \[N\].
    pub external_force_n: Vec<V3>,
    /// 1/m [1/kg]; 0 fixes a particle's translation (tests only).
    pub inverse_mass_kg: Vec<f64>,
    /// 1/I [1/(kg m²)]; 0 fixes its rotation.
    pub inverse_inertia: Vec<f64>,
    /// Net force on each particle at the last measured step \[N\] (zero on
    /// a fixed particle: there it is the support's reaction).
    pub net_force_n: Vec<V3>,
}

impl Particles {
    pub fn new(n: usize, mass_kg: f64, inertia_kg_m2: f64) -> Self {
        Self {
            displacement_m: vec![[0.0; 3]; n],
            velocity_m_s: vec![[0.0; 3]; n],
            angular_velocity_rad_s: vec![[0.0; 3]; n],
            external_force_n: vec![[0.0; 3]; n],
            inverse_mass_kg: vec![1.0 / mass_kg; n],
            inverse_inertia: vec![1.0 / inertia_kg_m2; n],
            net_force_n: vec![[0.0; 3]; n],
        }
    }

    pub fn len(&self) -> usize {
        self.displacement_m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.displacement_m.is_empty()
    }
}

/// Bonds of one lattice direction, indexed by slot.
#[derive(Debug, Clone)]
pub struct BondDir {
    /// The slot holds a lattice-neighbour pair.
    pub exists: Vec<bool>,
    /// A contact or parallel bond is still intact (always false for bond model `none`).
    pub intact: Vec<bool>,
    /// Incremental contact shear force on the upper particle \[N\].
    pub contact_shear_n: Vec<V3>,
    /// Parallel-bond shear force on the upper particle \[N\].
    pub bond_shear_n: Vec<V3>,
    /// Parallel-bond moment on the upper particle [N m] (−this on the lower).
    pub bond_moment_nm: Vec<V3>,
    /// What a parallel bond carried when it was made, which does not count
    /// toward its strength (see [`crate::bond_creation`]): normal force
    /// \[N\] (compression positive), shear force \[N\] and moment [N m] on
    /// the upper particle. Zero for bonds made unloaded.
    pub locked_normal_n: Vec<f64>,
    pub locked_shear_n: Vec<V3>,
    pub locked_moment_nm: Vec<V3>,
    /// Output of the last interaction pass: total force on the upper particle.
    pub force_n: Vec<V3>,
    /// Output: total moment on the lower particle (shear force about its
    /// centre `−R n × F_s`, minus the bond moment) [N m].
    pub moment_lower_nm: Vec<V3>,
    /// Output: total moment on the upper particle (`−R n × F_s` + bond moment).
    pub moment_upper_nm: Vec<V3>,
}

#[derive(Debug, Clone)]
pub struct Bonds {
    pub dirs: [BondDir; 3],
    /// Some bond carries a locked-in load (the kernel then checks the
    /// strength against what was added since).
    pub locked_in: bool,
}

impl Bonds {
    pub fn new(lattice: &Lattice, bonded: bool) -> Self {
        let n = lattice.particle_count;
        let dir = |d: usize| {
            let exists: Vec<bool> = (0..n).map(|p| lattice.slot_has_bond(d, p)).collect();
            let intact = if bonded {
                exists.clone()
            } else {
                vec![false; n]
            };
            BondDir {
                exists,
                intact,
                contact_shear_n: vec![[0.0; 3]; n],
                bond_shear_n: vec![[0.0; 3]; n],
                bond_moment_nm: vec![[0.0; 3]; n],
                locked_normal_n: vec![0.0; n],
                locked_shear_n: vec![[0.0; 3]; n],
                locked_moment_nm: vec![[0.0; 3]; n],
                force_n: vec![[0.0; 3]; n],
                moment_lower_nm: vec![[0.0; 3]; n],
                moment_upper_nm: vec![[0.0; 3]; n],
            }
        };
        Self {
            dirs: [dir(0), dir(1), dir(2)],
            locked_in: false,
        }
    }

    pub fn intact_count(&self) -> u64 {
        self.dirs
            .iter()
            .map(|d| d.intact.iter().filter(|&&b| b).count() as u64)
            .sum()
    }
}
