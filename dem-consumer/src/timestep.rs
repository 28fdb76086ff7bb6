//! Critical time step of the explicit (leapfrog) integration.
//!
//! Rule: assemble, bond by bond, the stiffness `K` and dashpot `C` matrices
//! of the lattice in its reference state with every spring at its stiffest
//! (contacts touching, bonds intact), over all integrated degrees of freedom
//! — translations and, when rotation is on, rotations with `I = 2/5 m R²`
//! and lever arm `R` (the contact point) — and bound the largest
//! eigenvalues of the mass-normalised matrices `M^-½ K M^-½` (→ `ω²_max`)
//! and `M^-½ C M^-½` (→ `c_max`) by Gershgorin's theorem (largest absolute
//! row sum). The central-difference scheme with explicit damping is stable
//! for `Δt ≤ 2/(c/2 + √(ω² + c²/4))`, i.e. `(2/ω)(√(1+ζ²) − ζ)`; the step
//! used is that bound times the material's safety factor.
//!
//! Why not `√(m/k)`: rotation makes the highest mode far stiffer than any
//! translation (uniform spin loads all four perpendicular contacts through
//! the lever arm: `ω² = 8 K R²/I = 20 K/m` for a contact stiffness `K`), and
//! the dashpots damp that mode at ζ√10, which shrinks the stable step
//! further. Gershgorin can only overestimate, so the bound is safe for any
//! lattice and mode.

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use crate::lattice::{AXES, Lattice};

/// Stiffnesses and dashpots of one bond in its stiffest state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondSprings {
    pub normal_n_m: f64,
    pub shear_n_m: f64,
    pub bending_nm: f64,
    pub twisting_nm: f64,
    pub normal_damping_n_s_m: f64,
    pub shear_damping_n_s_m: f64,
    /// Rotational dashpots on the relative spin [N m s].
    pub bending_damping_nm_s: f64,
    pub twisting_damping_nm_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStepBound {
    /// Upper bound of ω²_max [1/s²].
    pub omega_sq_max: f64,
    /// Upper bound of the largest mass-normalised damping eigenvalue [1/s].
    pub damping_max: f64,
    /// Stability limit 2/(c/2 + √(ω² + c²/4)) \[s\].
    pub critical_s: f64,
}

/// A pair's block over its twelve DOFs (u_i, θ_i, u_j, θ_j).
pub(crate) type M12 = SMatrix<f64, 12, 12>;
/// A pair's kinematics: three components over its twelve DOFs.
pub(crate) type Kinematics = SMatrix<f64, 3, 12>;

/// Contact-point kinematics of a pair along axis `e` with lever arm
/// `lever`: `B` maps the DOFs (u_i, θ_i, u_j, θ_j) to the relative
/// displacement `δ = u_j − u_i + lever·[e]×(θ_i + θ_j)`, `Γ` to the relative
/// rotation `φ = θ_j − θ_i`. Shared by the time-step bound and the static
/// stiffness so both see the same pair.
pub(crate) fn contact_kinematics(e: [f64; 3], lever: f64) -> (Kinematics, Kinematics) {
    let arm = Vector3::from(e).cross_matrix() * lever;
    let mut bm = Kinematics::zeros();
    let mut gm = Kinematics::zeros();
    // Entry by entry: `-I` would put −0 off the diagonal.
    for x in 0..3 {
        bm[(x, x)] = -1.0;
        bm[(x, 6 + x)] = 1.0;
        gm[(x, 3 + x)] = -1.0;
        gm[(x, 9 + x)] = 1.0;
    }
    bm.fixed_view_mut::<3, 3>(0, 3).copy_from(&arm);
    bm.fixed_view_mut::<3, 3>(0, 9).copy_from(&arm);
    (bm, gm)
}

/// `out += Bᵀ D B` for a 3×12 `B` and `D = a e eᵀ + b (I − e eᵀ)`, `e` a
/// lattice axis. Every column of such a `B` has at most one non-zero, so
/// each entry of the product is a single term and does not depend on the
/// order of the sums.
pub(crate) fn btdb(bm: &Kinematics, e: [f64; 3], a: f64, b: f64, out: &mut M12) {
    let d = Matrix3::from_fn(|r, c| {
        let eye = if r == c { 1.0 } else { 0.0 };
        a * e[r] * e[c] + b * (eye - e[r] * e[c])
    });
    *out += bm.transpose() * d * bm;
}

/// Gershgorin bound of the mass-normalised stiffness and damping matrices.
/// `mass` and `inertia` are per particle (after mass scaling).
pub fn critical_time_step(
    lattice: &Lattice,
    springs: &BondSprings,
    mass_kg: f64,
    inertia_kg_m2: f64,
    rotation: bool,
) -> TimeStepBound {
    let r = lattice.radius_m;
    let ndof = if rotation { 6 } else { 3 };
    // Per-particle assembled self block (signs kept, so opposite bonds can
    // cancel) and the absolute row sums of the couplings to neighbours.
    let n = lattice.particle_count;
    let mut self_k = vec![Matrix6::<f64>::zeros(); n];
    let mut self_c = vec![Matrix6::<f64>::zeros(); n];
    let mut off_k = vec![Vector6::<f64>::zeros(); n];
    let mut off_c = vec![Vector6::<f64>::zeros(); n];
    let scale_of = |dof: usize| {
        if dof % 6 < 3 {
            mass_kg.sqrt()
        } else {
            inertia_kg_m2.sqrt()
        }
    };
    for (d, &e) in AXES.iter().enumerate() {
        // Contact-point relative displacement δ = u_j − u_i + R [e]× (θ_i + θ_j),
        // relative rotation φ = θ_j − θ_i. DOFs: u_i, θ_i, u_j, θ_j.
        let (bm, gm) = contact_kinematics(e, r);
        let mut kb = M12::zeros();
        let mut cb = M12::zeros();
        btdb(&bm, e, springs.normal_n_m, springs.shear_n_m, &mut kb);
        if rotation {
            btdb(&gm, e, springs.twisting_nm, springs.bending_nm, &mut kb);
        }
        btdb(
            &bm,
            e,
            springs.normal_damping_n_s_m,
            springs.shear_damping_n_s_m,
            &mut cb,
        );
        if rotation {
            btdb(
                &gm,
                e,
                springs.twisting_damping_nm_s,
                springs.bending_damping_nm_s,
                &mut cb,
            );
        }
        let used = |dof: usize| dof % 6 < ndof;
        for p in 0..n {
            if !lattice.slot_has_bond(d, p) {
                continue;
            }
            let q = p + lattice.strides[d];
            for a in 0..12 {
                if !used(a) {
                    continue;
                }
                let (pa, la) = if a < 6 { (p, a) } else { (q, a - 6) };
                for b in 0..12 {
                    if !used(b) {
                        continue;
                    }
                    let s = scale_of(a) * scale_of(b);
                    let (kv, cv) = (kb[(a, b)] / s, cb[(a, b)] / s);
                    if (a < 6) == (b < 6) {
                        self_k[pa][(la, b % 6)] += kv;
                        self_c[pa][(la, b % 6)] += cv;
                    } else {
                        off_k[pa][la] += kv.abs();
                        off_c[pa][la] += cv.abs();
                    }
                }
            }
        }
    }
    let mut omega_sq: f64 = 0.0;
    let mut damping: f64 = 0.0;
    for p in 0..n {
        for a in 0..ndof {
            let rk: f64 = (0..ndof).map(|b| self_k[p][(a, b)].abs()).sum::<f64>() + off_k[p][a];
            let rc: f64 = (0..ndof).map(|b| self_c[p][(a, b)].abs()).sum::<f64>() + off_c[p][a];
            omega_sq = omega_sq.max(rk);
            damping = damping.max(rc);
        }
    }
    let critical_s = if omega_sq > 0.0 || damping > 0.0 {
        2.0 / (0.5 * damping + (omega_sq + 0.25 * damping * damping).sqrt())
    } else {
        f64::INFINITY
    };
    TimeStepBound {
        omega_sq_max: omega_sq,
        damping_max: damping,
        critical_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_particle_chain_matches_the_analytic_limit() {
        // Law: an undamped spring K between two masses m has ω² = 2K/m, and
        // leapfrog is stable for Δt < 2/ω. Gershgorin is exact here.
        let l = Lattice::new([2, 1, 1], 1.0).unwrap();
        let s = BondSprings {
            normal_n_m: 3.0,
            shear_n_m: 0.0,
            bending_nm: 0.0,
            twisting_nm: 0.0,
            normal_damping_n_s_m: 0.0,
            shear_damping_n_s_m: 0.0,
            bending_damping_nm_s: 0.0,
            twisting_damping_nm_s: 0.0,
        };
        let b = critical_time_step(&l, &s, 2.0, 1.0, false);
        assert!((b.omega_sq_max - 3.0).abs() < 1e-12);
        assert!((b.critical_s - 2.0 / 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn rotation_dominates_a_cubic_lattice() {
        // Law: uniform spin of an interior sphere loads its four
        // perpendicular contacts at lever arm R: ω² = 8 K R²/I = 20 K/m,
        // above every translational mode (≤ 4(K_n + 2K_s)/m = 12 K/m).
        let l = Lattice::new([3, 3, 3], 0.5).unwrap();
        let (k, m) = (2.0, 1.0);
        let s = BondSprings {
            normal_n_m: k,
            shear_n_m: k,
            bending_nm: 0.0,
            twisting_nm: 0.0,
            normal_damping_n_s_m: 0.0,
            shear_damping_n_s_m: 0.0,
            bending_damping_nm_s: 0.0,
            twisting_damping_nm_s: 0.0,
        };
        let inertia = 0.4 * m * 0.25;
        let t = critical_time_step(&l, &s, m, inertia, false);
        let r = critical_time_step(&l, &s, m, inertia, true);
        assert!(t.omega_sq_max >= 12.0 * k / m - 1e-9);
        assert!(r.omega_sq_max >= 20.0 * k / m);
        assert!(r.critical_s < t.critical_s);
    }
}
