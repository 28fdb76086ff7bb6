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
//! motion: after every step the mass-weighted rigid-body velocity — the
//! `(V, Ω)` that carries the aggregate's linear momentum and its angular
//! momentum about the current centroid (orbital plus, when rotation is
//! integrated, spin) — is subtracted from every particle. The support's
//! reaction is the mean of the load's resultant force and moment (zero
//! when the load is self-equilibrated, as Eq. 11's always is) and does no
//! work on the deformation; relative motion is untouched, and the
//! aggregate neither drifts nor turns. A lattice with a fixed particle
//! (tests only) is already supported and is left alone.
//!
//! Without integrated spins a rigid rotation slips every contact and bond,
//! so the shear springs resist it (their force pairs carry a net moment
//! when particle moments are not integrated) and the free aggregate finds
//! its own orientation: there only the translation is held. The rotation
//! is held too when nothing can resist it — no bonds and no shear at the
//! contacts (frictionless or zero shear stiffness).
//!
//! The sums run serially in particle order after the kernel pass, so the
//! result does not depend on the thread count.

use nalgebra::{Matrix3, Vector3};

use crate::lattice::Lattice;
use crate::state::Particles;
use crate::vec3::{V3, add, cross, scale, sub};

/// The aggregate's rigid-body velocity removal (see the module docs).
#[derive(Debug, Clone)]
pub struct RigidBodyHold {
    /// Reference positions relative to the reference centroid \[m\].
    reference_m: Vec<V3>,
    /// Hold the rigid rotation too (see the module docs).
    rotation: bool,
}

impl RigidBodyHold {
    /// `rotation` = hold the rigid rotation as well as the translation.
    pub fn new(lattice: &Lattice, rotation: bool) -> Self {
        let n = lattice.particle_count;
        let mut c = [0.0; 3];
        for p in 0..n {
            c = add(c, lattice.position_m(p));
        }
        let c = scale(c, 1.0 / n.max(1) as f64);
        Self {
            reference_m: (0..n).map(|p| sub(lattice.position_m(p), c)).collect(),
            rotation,
        }
    }

    /// Subtract the rigid-body velocity from `particles` after a step of
    /// `time_step_s`, and its share of that step's displacement update (as
    /// if removed before it); `spins` = spins are integrated (they carry
    /// angular momentum and take `Ω`).
    pub fn apply(&self, particles: &mut Particles, spins: bool, time_step_s: f64) {
        let n = particles.len();
        if n == 0 || particles.inverse_mass_kg.contains(&0.0) {
            return;
        }
        let mut mass = 0.0;
        let mut moment = [0.0; 3];
        for p in 0..n {
            let m = 1.0 / particles.inverse_mass_kg[p];
            mass += m;
            moment = add(moment, scale(particles.displacement_m[p], m));
        }
        // Centroid offset from the reference centroid.
        let shift = scale(moment, 1.0 / mass);
        let mut linear = [0.0; 3];
        let mut angular = Vector3::zeros();
        let mut inertia = Matrix3::zeros();
        for p in 0..n {
            let m = 1.0 / particles.inverse_mass_kg[p];
            let r = sub(add(self.reference_m[p], particles.displacement_m[p]), shift);
            let v = particles.velocity_m_s[p];
            linear = add(linear, scale(v, m));
            angular += Vector3::from(scale(cross(r, v), m));
            let rv = Vector3::from(r);
            inertia += (Matrix3::identity() * rv.norm_squared() - rv * rv.transpose()) * m;
            if spins && particles.inverse_inertia[p] > 0.0 {
                let i = 1.0 / particles.inverse_inertia[p];
                angular += Vector3::from(particles.angular_velocity_rad_s[p]) * i;
                inertia += Matrix3::identity() * i;
            }
        }
        let velocity = scale(linear, 1.0 / mass);
        let spin: V3 = if self.rotation {
            (pseudo_inverse(&inertia) * angular).into()
        } else {
            [0.0; 3]
        };
        for p in 0..n {
            let r = sub(add(self.reference_m[p], particles.displacement_m[p]), shift);
            let rigid = add(velocity, cross(spin, r));
            let v = &mut particles.velocity_m_s[p];
            *v = sub(*v, rigid);
            let u = &mut particles.displacement_m[p];
            *u = sub(*u, scale(rigid, time_step_s));
            if spins && particles.inverse_inertia[p] > 0.0 {
                let w = &mut particles.angular_velocity_rad_s[p];
                *w = sub(*w, spin);
            }
        }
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
