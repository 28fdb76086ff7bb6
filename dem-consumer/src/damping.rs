//! Damping. Two kinds, chosen by the material (`damping.kind`):
//!
//! * **viscous** (the paper): a dashpot on every interaction that carries a
//!   spring, on the normal and the shear relative velocity at the contact
//!   point (rotation included), with coefficient `2ζ√(K m_i m_j/(m_i+m_j))`.
//!   `K` is the stiffness the interaction has *at that moment*: the contact
//!   spring while the balls touch (or a contact bond holds), plus `k̄A` while
//!   a parallel bond holds. Using the active stiffness keeps every pair at
//!   the damping ratio ζ: a stiff contact's coefficient on a soft bond alone
//!   would overdamp it by `√(K/k̄A)` (×17 for Table 1) and stall relaxation.
//!   A parallel bond's bending and twisting springs get their own rotational
//!   dashpots on the relative spin `ω_j − ω_i`, `2ζ√(k̄_n I · I_p/2)` and
//!   `2ζ√(k̄_s J · I_p/2)` (`I_p/2` the reduced moment of inertia of the
//!   pair): a relative rotation that slips no contact point — equal and
//!   opposite spins (a bending "gear" mode) or a twist about the bond axis —
//!   moves no translational dashpot, and without these it rings forever
//!   and a loaded frame never settles.
//! * **local** (PFC's non-viscous damping): each force and moment component
//!   on a particle is reduced by `α |F| sign(v)`. It needs no stiffness and
//!   does not damp rigid-body motion less than deformation.

use crate::vec3::V3;

/// Viscous coefficients indexed by the interaction state:
/// bit 0 = contact spring active, bit 1 = parallel bond intact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ViscousTable {
    pub normal_n_s_m: [f64; 4],
    pub shear_n_s_m: [f64; 4],
    /// Rotational dashpots of an intact parallel bond: bending and twist [N m s].
    pub bending_nm_s: f64,
    pub twisting_nm_s: f64,
}

impl ViscousTable {
    /// `ratio` ζ, reduced mass `m_eff`, contact stiffnesses `(K_n, K_s)`,
    /// parallel-bond stiffnesses `(k̄_n A, k̄_s A)` and rotational stiffnesses
    /// `(k̄_n I, k̄_s J)` (zero if none), reduced moment of inertia `i_eff`.
    pub fn new(
        ratio: f64,
        m_eff: f64,
        contact: (f64, f64),
        bond: (f64, f64),
        bond_rotation: (f64, f64),
        i_eff: f64,
    ) -> Self {
        let c = |k: f64| 2.0 * ratio * (k * m_eff).sqrt();
        let c_rot = |k: f64| 2.0 * ratio * (k * i_eff).sqrt();
        let mut t = Self {
            bending_nm_s: c_rot(bond_rotation.0),
            twisting_nm_s: c_rot(bond_rotation.1),
            ..Self::default()
        };
        for state in 0..4 {
            let kc = if state & 1 != 0 { 1.0 } else { 0.0 };
            let kb = if state & 2 != 0 { 1.0 } else { 0.0 };
            t.normal_n_s_m[state] = c(kc * contact.0 + kb * bond.0);
            t.shear_n_s_m[state] = c(kc * contact.1 + kb * bond.1);
        }
        t
    }
}

/// PFC local damping of one force component: `F − α|F| sign(v)`.
#[inline(always)]
pub fn local(f: V3, v: V3, alpha: f64) -> V3 {
    let one = |f: f64, v: f64| {
        if v > 0.0 {
            f - alpha * f.abs()
        } else if v < 0.0 {
            f + alpha * f.abs()
        } else {
            f
        }
    };
    [one(f[0], v[0]), one(f[1], v[1]), one(f[2], v[2])]
}
