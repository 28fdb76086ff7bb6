//! The aggregate held against rigid-body motion.
//!
//! **Why.** A frame's capillary forces are dead loads: fixed vectors built
//! from the lattice directions `û_pj` (Eq. 11). Every face pulls its four
//! corner particles toward its centre, so the load has zero net force and
//! zero net moment in the reference configuration, but not in a rotated
//! one. Turning the free aggregate by a small angle θ about a unit axis
//! `e` through its centroid changes the loads' moment by `θ k_e`, with
//!
//! ```text
//! k_e = −Σ_p F_p · (r_p − (r_p·e) e)        (r_p from the centroid)
//! ```
//!
//! which is positive for inward (compressive) loads: a negative rotational
//! stiffness. Where a rigid rotation costs no elastic energy — particles
//! spin, so the pair's contact points do not slip, or nothing resists
//! shear — the loaded equilibrium of a free aggregate is unstable and
//! leaves at the rate `√(k_e / I_e)` (`I_e` its moment of inertia about
//! `e`): 2.1·10⁷ 1/s about the long axis of the saturated 5×5×10 lattice at
//! f = 7·10⁻⁸ N, 1.5·10⁻⁴ per step of the Table 1 material. The finite-
//! difference Jacobian of the kernel shows exactly this: its symmetric part
//! has three negative eigenvalues, whose modes are the three rigid
//! rotations with the rates above, and no other (tests/held_load.rs).
//!
//! **What is done.** The model is small-displacement statics in the
//! lattice frame: the static engine removes each cluster's rigid-body part
//! from the load and from the displacement. The dynamic engine makes the
//! same statement with a support that holds the aggregate's rigid-body
//! motion: every [`HOLD_INTERVAL`] steps the mass-weighted rigid-body part
//! of the displacement (translation and small rotation about the reference
//! centroid) and of the velocity (the `(V, Ω)` that carries the linear and
//! the angular momentum, spins included when they are integrated) is
//! removed from every particle. Both are projections on the reference
//! configuration's rigid modes, as in the static engine. The support's
//! reaction is the mean of the load's resultant force and moment (zero for
//! every frame of Eq. 11) and does no work on the deformation; relative
//! motion is untouched. Between two holds a rigid rotation grows by
//! `(λ·16Δt)² ≈ 6·10⁻⁶` of itself at most, so holding every step buys
//! nothing, while its serial pass cost 15–20 % of a one-thread step and
//! most of the two-thread speed-up (kernel benchmark). A lattice with a
//! fixed particle (tests only) is already supported and is left alone.
//!
//! Without integrated spins a rigid rotation slips every contact and bond,
//! so the shear springs resist it (their force pairs carry a net moment
//! when particle moments are not integrated) and the free aggregate finds
//! its own orientation: there only the translation is held. The rotation
//! is held too when nothing can resist it — no bonds and no shear at the
//! contacts (frictionless or zero shear stiffness).
//!
//! The sums run serially in particle order, so the result does not depend
//! on the thread count.

use nalgebra::{Matrix3, Vector3};

use crate::lattice::{Lattice, orbital_inertia_m2};
use crate::state::Particles;

/// Steps between two removals of the rigid-body motion.
pub const HOLD_INTERVAL: u64 = 16;

/// The aggregate's rigid-body motion removal (see the module docs).
#[derive(Debug, Clone)]
pub struct RigidBodyHold {
    /// Reference positions relative to the reference centroid \[m\].
    reference_m: Vec<Vector3<f64>>,
    /// Hold the rigid rotation too (see the module docs).
    rotation: bool,
    /// Pseudo-inverse of the orbital inertia tensor per unit particle mass
    /// `Σ (|r|² 1 − r rᵀ)` \[1/m²\], and of the same plus the spins'
    /// `n I_p/m` (velocities when spins are integrated).
    orbital_inv: Matrix3<f64>,
    with_spins_inv: Matrix3<f64>,
    /// `I_p / m` of one particle \[m²\].
    spin_per_mass_m2: f64,
    steps: u64,
}

impl RigidBodyHold {
    /// `rotation` = hold the rigid rotation as well as the translation;
    /// `mass_kg`, `inertia_kg_m2` of one particle.
    pub fn new(lattice: &Lattice, rotation: bool, mass_kg: f64, inertia_kg_m2: f64) -> Self {
        let n = lattice.particle_count;
        let c = lattice.centroid_m(0..n);
        let reference_m: Vec<Vector3<f64>> = (0..n)
            .map(|p| Vector3::from(lattice.position_m(p)) - c)
            .collect();
        let orbital = orbital_inertia_m2(reference_m.iter().copied());
        let spin_per_mass_m2 = inertia_kg_m2 / mass_kg;
        let with_spins = orbital + Matrix3::identity() * (n as f64 * spin_per_mass_m2);
        Self {
            reference_m,
            rotation,
            orbital_inv: pseudo_inverse(&orbital),
            with_spins_inv: pseudo_inverse(&with_spins),
            spin_per_mass_m2,
            steps: 0,
        }
    }

    /// Count a step; every [`HOLD_INTERVAL`]-th one removes the rigid-body
    /// motion. `spins` = spins are integrated (they carry angular momentum
    /// and take `Ω`).
    pub fn after_step(&mut self, particles: &mut Particles, spins: bool) {
        self.steps += 1;
        if self.steps.is_multiple_of(HOLD_INTERVAL) {
            self.remove(particles, spins);
        }
    }

    /// `(Σ x_p, Σ r_p × x_p)` over the particles, in particle order.
    fn sums(&self, x: &[[f64; 3]]) -> (Vector3<f64>, Vector3<f64>) {
        let (mut sum, mut moment) = (Vector3::zeros(), Vector3::zeros());
        for (&x, r) in x.iter().zip(&self.reference_m) {
            let x = Vector3::from(x);
            sum += x;
            moment += r.cross(&x);
        }
        (sum, moment)
    }

    /// The held rigid-body part `a + b × r` of a per-particle field with
    /// sums `(Σ x, Σ r × x)` over `n` particles: its mean, and its
    /// rotation about the reference centroid when that is held (`Σ r = 0`,
    /// so the mean does not enter the moment).
    fn rigid_part(
        &self,
        (sum, moment): (Vector3<f64>, Vector3<f64>),
        n: usize,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let turn = if self.rotation {
            self.orbital_inv * moment
        } else {
            Vector3::zeros()
        };
        (sum * (1.0 / n as f64), turn)
    }

    /// Remove the mass-weighted rigid-body part of the displacement and of
    /// the velocity (equal particle masses, as every lattice has).
    fn remove(&self, particles: &mut Particles, spins: bool) {
        let n = particles.len();
        if n == 0 || particles.inverse_mass_kg.contains(&0.0) {
            return;
        }
        let (shift, turn) = self.rigid_part(self.sums(&particles.displacement_m), n);
        let (sv, rv) = self.sums(&particles.velocity_m_s);
        let (drift, spin) = if spins && self.rotation {
            // Integrated spins carry angular momentum too: Ω takes them.
            let sw = particles
                .angular_velocity_rad_s
                .iter()
                .fold(Vector3::zeros(), |a, &w| a + Vector3::from(w));
            let spin = self.with_spins_inv * (rv + sw * self.spin_per_mass_m2);
            (sv * (1.0 / n as f64), spin)
        } else {
            self.rigid_part((sv, rv), n)
        };
        for (p, r) in self.reference_m.iter().enumerate() {
            let u = &mut particles.displacement_m[p];
            *u = (Vector3::from(*u) - (shift + turn.cross(r))).into();
            let v = &mut particles.velocity_m_s[p];
            *v = (Vector3::from(*v) - (drift + spin.cross(r))).into();
            if spins {
                let w = &mut particles.angular_velocity_rad_s[p];
                *w = (Vector3::from(*w) - spin).into();
            }
        }
    }
}

impl RigidBodyHold {
    /// `Σ_p |F_p − R_p|` \[N\]: the particles' net forces less the
    /// support's reaction `R_p = A + B × r_p`, the projection of the net
    /// forces on the held rigid modes (mean force, and moment about the
    /// reference centroid when the rotation is held). The loads are dead
    /// vectors: in the deformed configuration their moment is of order
    /// `u/R` of the load (zero only in the reference one, or for a
    /// symmetric frame), and the support takes it. Counted as imbalance,
    /// it floored the unbalanced ratio of an uneven frame at 10⁻⁸–10⁻⁷
    /// (4×4×6, Table 1, f = 7·10⁻⁸ N) with the particles at rest.
    pub fn unsupported_force_sum_n(&self, particles: &Particles) -> f64 {
        let net = &particles.net_force_n;
        let n = net.len();
        if n == 0 || particles.inverse_mass_kg.contains(&0.0) {
            return net.iter().map(|&f| Vector3::from(f).norm()).sum();
        }
        let (mean, turn) = self.rigid_part(self.sums(net), n);
        net.iter()
            .zip(&self.reference_m)
            .map(|(&f, r)| (Vector3::from(f) - (mean + turn.cross(r))).norm())
            .sum()
    }
}

/// Inverse of a symmetric positive semi-definite 3×3 matrix on its range: a
/// line of particles without spins has no inertia about its axis, and no
/// rigid rotation about it to remove.
fn pseudo_inverse(a: &Matrix3<f64>) -> Matrix3<f64> {
    let eig = a.symmetric_eigen();
    let floor = 1e-12 * eig.eigenvalues.amax();
    let mut inv = Matrix3::zeros();
    for k in 0..3 {
        let l = eig.eigenvalues[k];
        if l > floor {
            let v = eig.eigenvectors.column(k);
            inv += v * v.transpose() / l;
        }
    }
    inv
}
