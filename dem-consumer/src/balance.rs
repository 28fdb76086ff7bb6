//! The dynamic engine's convergence measure, defined only here.
//!
//! **Unbalanced-force ratio**:
//!
//! ```text
//!            mean_p |F_ext,p + Σ_b F_b→p|
//! ratio = ───────────────────────────────────────────────
//!          max( mean_b |F_b,elastic| , mean_p |F_ext,p| )
//! ```
//!
//! Numerator: the net force on each particle (capillary + all interaction
//! forces including dashpots, before local damping), averaged over all
//! particles. Denominator: the elastic interaction force (contact + bond,
//! without dashpots) averaged over all lattice-neighbour pairs (broken and
//! separated pairs count as zero), or the mean applied force if that is
//! larger — the guard that keeps the ratio finite and ≤ 1 at the first step
//! of a loading, when no interaction carries force yet. Zero numerator
//! (e.g. all forces zero) gives 0. Moments are not part of the measure.
//! Measured at the forces of each step (before that step's integration).
//! Particles held fixed (inverse mass 0; only tests do this) are left out
//! of the numerator: their net force is a support reaction. For the same
//! reason the net forces are taken less the reaction of the support that
//! holds the aggregate's rigid-body motion (their projection on the held
//! rigid modes, [`crate::rigid_body::RigidBodyHold::unsupported_force_sum_n`]):
//! the dead capillary loads have a moment of order u/R in the deformed
//! configuration, which the support carries.

/// The convergence measure; see the module documentation.
pub fn unbalanced_ratio(
    net_force_sum_n: f64,
    particles: usize,
    interaction_force_sum_n: f64,
    bonds: usize,
    mean_external_force_n: f64,
) -> f64 {
    let num = net_force_sum_n / particles.max(1) as f64;
    let den = (interaction_force_sum_n / bonds.max(1) as f64).max(mean_external_force_n);
    if num == 0.0 {
        0.0
    } else if den > 0.0 {
        num / den
    } else {
        f64::INFINITY
    }
}
