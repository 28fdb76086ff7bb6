//! Approximate local-update solver: residual "push" relaxation (Southwell
//! relaxation with a work queue, over-relaxed) on the growing unknown set,
//! the residual kept across events.
//!
//! State: u on the unknowns and r = b − K u there. A node that joins has
//! u = 0, so only its own residual is new (r_v = b_v + Σ g_vj u_j); the
//! rows of its neighbours do not change (K is one fixed matrix). Every
//! node with |r_i| > τ_i is then relaxed, u_i += ω r_i/K_ii, which leaves
//! (1 − ω) r_i at i and adds g_ij·ω r_i/K_ii at each unknown neighbour
//! (queued if it crosses its threshold). Because r is never discarded,
//! what one event leaves below threshold is carried into later events
//! instead of being lost, so the invariant after *every* solve is
//!
//! ```text
//! |b − K u|_i ≤ τ_i = tol · K_ii · u∞     at every unknown i,
//! ```
//!
//! i.e. no node's pending Jacobi correction exceeds tol·u∞.
//!
//! What it means for the fluxes: the error is u* − u = K⁻¹ r, and the
//! meniscus fluxes F_m = Σ_j g_mj u_j are off by F*_m − F_m = Σ_i h_i^m r_i
//! with h_i^m the probability that a random walk from i is absorbed at
//! meniscus m (Σ_m h_i^m ≤ 1). Hence Σ_m |F*_m − F_m| ≤ Σ_i |r_i|, which
//! the caller can evaluate from u alone
//! ([`super::VapourField::flux_error_bound`]); it is a bound, typically far
//! above the actual error (the tests report both).
//!
//! Correction of the total: summed over the menisci, Σ_m h_i^m = 1 − h_i^far
//! where h_i^far, the probability of reaching the far field first, is
//! exactly u*_i/u∞ (both are harmonic with 0 at the menisci and 1 resp. u∞
//! at the far field). So the total meniscus flux is short by exactly
//!
//! ```text
//! F* − F = Σ_i (1 − u*_i/u∞) r_i  ≈  C = Σ_i (1 − u_i/u∞) r_i,
//! ```
//!
//! whose own error, Σ_i (u_i − u*_i) r_i / u∞, is a product of two
//! tolerance-sized quantities: second order. The solver keeps Σ r_i and
//! Σ u_i r_i up to date in every update (O(1) extra per touched entry), and
//! the event loop stretches time by 1 + C/F (`Simulation::step`). Measured
//! at 10×10×20 (tol 1e-5): drying-time error 2·10⁻³ without, 1·10⁻⁵ with.
//!
//! Work: each event's new residual (the flux the node carried as a
//! meniscus) is spread until every node is below τ; the number of
//! relaxations depends on the tolerance and on the local geometry (the
//! walk to the nearest menisci or the far field), not on the network size.
//! ω = 1.6 was measured against 1.0, 1.3 and 1.8 at 10×10×20 (tolerance
//! 1e-5: 52, 34, 22 and 24 million relaxations for a full drying).

use std::collections::VecDeque;

use super::{GrowingSolver, diagonal, far_field_rhs};
use crate::error::Error;
use crate::network::Network;

/// Over-relaxation factor of a push.
const OMEGA: f64 = 1.6;

pub struct LocalSolver {
    /// b = far-field conductance · u∞.
    rhs: Vec<f64>,
    diag: Vec<f64>,
    /// τ_i [kg/s].
    threshold: Vec<f64>,
    /// r = b − K u on the unknowns [kg/s]; 0 elsewhere.
    r: Vec<f64>,
    queued: Vec<bool>,
    queue: VecDeque<u32>,
    /// Nodes whose u changed in the last grow (no duplicates).
    changed: Vec<u32>,
    changed_mark: Vec<bool>,
    relaxations: u64,
    /// Σ r_i over the unknowns [kg/s], updated with every change of r.
    sum_r: f64,
    /// Σ u_i r_i over the unknowns [kg/s], updated with every change of u or r.
    sum_ur: f64,
    u_far: f64,
    /// Relaxations since the two sums were last recomputed from scratch.
    since_resum: u64,
}

/// The two running sums are recomputed (O(N)) after this many relaxations
/// per node, so their round-off cannot build up over 10⁹ updates; the
/// amortised cost is under 1/16 of a relaxation each.
const RESUM_RELAXATIONS_PER_NODE: u64 = 16;

impl LocalSolver {
    pub fn new(net: &Network, u_far: f64, tolerance: f64) -> Self {
        let n = net.node_count;
        let diag: Vec<f64> = (0..n).map(|i| diagonal(net, i)).collect();
        Self {
            rhs: far_field_rhs(net, u_far),
            threshold: diag.iter().map(|d| tolerance * d * u_far).collect(),
            diag,
            r: vec![0.0; n],
            queued: vec![false; n],
            queue: VecDeque::new(),
            changed: Vec::new(),
            changed_mark: vec![false; n],
            relaxations: 0,
            sum_r: 0.0,
            sum_ur: 0.0,
            u_far,
            since_resum: 0,
        }
    }

    fn resum(&mut self, u: &[f64]) {
        // r and u vanish off the unknowns, so all nodes can be summed.
        self.sum_r = self.r.iter().sum();
        self.sum_ur = self.r.iter().zip(u).map(|(r, u)| r * u).sum();
        self.since_resum = 0;
    }

    fn enqueue(&mut self, i: usize) {
        if !self.queued[i] && self.r[i].abs() > self.threshold[i] {
            self.queued[i] = true;
            self.queue.push_back(i as u32);
        }
    }
}

impl GrowingSolver for LocalSolver {
    fn grow(
        &mut self,
        net: &Network,
        active: &[bool],
        new: &[u32],
        u: &mut [f64],
    ) -> Result<(), Error> {
        for &v in &self.changed {
            self.changed_mark[v as usize] = false;
        }
        self.changed.clear();
        for &v in new {
            let v = v as usize;
            // u_v = 0 and u vanishes off the unknowns, so this is b_v − (K u)_v.
            let mut r = self.rhs[v];
            for k in net.neighbours(v) {
                r += net.adj_conductance[k] * u[net.adj_node[k] as usize];
            }
            self.r[v] = r;
            self.sum_r += r;
            self.enqueue(v);
        }
        while let Some(i) = self.queue.pop_front() {
            let i = i as usize;
            self.queued[i] = false;
            let ri = self.r[i];
            let delta = OMEGA * ri / self.diag[i];
            let ri_new = (1.0 - OMEGA) * ri;
            self.sum_r += ri_new - ri;
            self.sum_ur += (u[i] + delta) * ri_new - u[i] * ri;
            u[i] += delta;
            self.r[i] = ri_new;
            if !self.changed_mark[i] {
                self.changed_mark[i] = true;
                self.changed.push(i as u32);
            }
            for k in net.neighbours(i) {
                let j = net.adj_node[k] as usize;
                if active[j] {
                    let dr = net.adj_conductance[k] * delta;
                    self.sum_r += dr;
                    self.sum_ur += u[j] * dr;
                    self.r[j] += dr;
                    self.enqueue(j);
                }
            }
            // Over-relaxation can leave i above its threshold again.
            self.enqueue(i);
            self.relaxations += 1;
            self.since_resum += 1;
        }
        if self.since_resum > RESUM_RELAXATIONS_PER_NODE * self.r.len() as u64 {
            self.resum(u);
        }
        Ok(())
    }

    fn changed_nodes(&self) -> Option<&[u32]> {
        Some(&self.changed)
    }

    fn iterations(&self) -> u64 {
        self.relaxations
    }

    fn pending_meniscus_flux(&self) -> f64 {
        self.sum_r - self.sum_ur / self.u_far
    }

    fn threshold(&self, i: usize) -> Option<f64> {
        Some(self.threshold[i])
    }
}
