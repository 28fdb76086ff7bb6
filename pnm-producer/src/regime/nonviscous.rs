//! Nonviscous liquid (capillary pumping, invasion percolation): a cluster's
//! liquid pressure is uniform, so the whole evaporation of the cluster is
//! drawn from one throat, the one among its gas-touching throats with the
//! lowest entry pressure 2σ/r, i.e. the largest radius. Ties go to the
//! lower throat index, so equal radii (std = 0) stay deterministic. A
//! partly drained throat can lose that role when a split exposes a wider
//! one; it then keeps its liquid until it is the widest again.
//!
//! Bookkeeping is incremental: each cluster keeps its summed flux (updated
//! by the change of each throat's share; a split moves the pieces' shares
//! to their new labels; recomputed from scratch every 64 events or front/16, so
//! round-off cannot accumulate) and a max-heap of its gas-touching throats
//! (stale entries are dropped when they surface).

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

use protocol::EffectCounter;

use super::{CLUSTER_LABELLING, FluxChange, Regime, RegimeError};
use crate::clusters::{Change, Clusters, NO_CLUSTER};
use crate::network::{NO_THROAT, Network};
use crate::phase::{Emptied, IndexSet, Phase};

/// Heap key: widest first, then lowest throat index.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Candidate {
    radius_m: f64,
    throat: Reverse<u32>,
}

impl Eq for Candidate {}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> Ordering {
        self.radius_m
            .total_cmp(&other.radius_m)
            .then(self.throat.cmp(&other.throat))
    }
}

pub struct Nonviscous {
    clusters: Clusters,
    /// Summed meniscus flux per cluster label [kg/s].
    rate: Vec<f64>,
    /// Gas-touching throats per cluster label.
    heap: Vec<BinaryHeap<Candidate>>,
    /// The share of each meniscus throat currently counted in `rate`.
    counted: Vec<f64>,
    /// Per cluster label: throats with a nonzero counted share. A cluster
    /// with none has rate exactly 0, whatever round-off the deltas left
    /// (a cluster whose menisci all face an unsolved pocket draws nothing).
    carriers: Vec<u32>,
    /// Labels holding liquid.
    live: IndexSet,
    /// Recompute all sums at the next rates (set at the start).
    recount: bool,
    /// Delta updates since the last full recount.
    deltas: u32,
}

/// Delta updates allowed between full recounts (bounds round-off drift),
/// or one per 16 meniscus throats if that is more: a recount is O(front),
/// so this keeps its amortised cost per event bounded as the front grows.
const RECOUNT_EVERY: u32 = 64;

impl Nonviscous {
    pub fn new(net: &Network, phase: &Phase) -> Self {
        let clusters = Clusters::label_all(net, phase);
        let mut live = IndexSet::new(net.throat_count + 1);
        let mut heap = Vec::new();
        for c in 0..clusters.id_bound() {
            live.insert(c as u32);
            heap.push(BinaryHeap::new());
        }
        let clusters_len = clusters.id_bound();
        let mut nv = Self {
            rate: vec![0.0; clusters_len],
            clusters,
            heap,
            counted: vec![0.0; net.throat_count],
            carriers: vec![0; clusters_len],
            live,
            recount: true,
            deltas: 0,
        };
        for &t in phase.meniscus_throats.as_slice() {
            nv.push(net, t);
        }
        nv
    }

    pub fn clusters(&self) -> &Clusters {
        &self.clusters
    }

    fn push(&mut self, net: &Network, t: u32) {
        let c = self.clusters.label(t as usize);
        if c != NO_CLUSTER {
            self.heap[c as usize].push(Candidate {
                radius_m: net.throat_radius_m[t as usize],
                throat: Reverse(t),
            });
        }
    }

    fn ensure_label(&mut self, c: u32) {
        let c = c as usize;
        if self.rate.len() <= c {
            self.rate.resize(c + 1, 0.0);
            self.carriers.resize(c + 1, 0);
            self.heap.resize_with(c + 1, BinaryHeap::new);
        }
    }

    /// The widest gas-touching throat of cluster c (dropping stale entries).
    fn invader(&mut self, phase: &Phase, c: u32) -> Option<u32> {
        let heap = &mut self.heap[c as usize];
        while let Some(top) = heap.peek() {
            let t = top.throat.0;
            if phase.wet[t as usize] && self.clusters.label(t as usize) == c {
                return Some(t);
            }
            heap.pop();
        }
        None
    }
}

impl Regime for Nonviscous {
    fn name(&self) -> &'static str {
        "nonviscous"
    }

    fn rates(
        &mut self,
        net: &Network,
        phase: &Phase,
        changed: FluxChange<'_>,
        out: &mut Vec<(u32, f64)>,
    ) -> Result<(), RegimeError> {
        match changed {
            FluxChange::Nodes(nodes)
                if !self.recount
                    && (self.deltas as usize)
                        < (RECOUNT_EVERY as usize).max(phase.meniscus_throats.len() / 16) =>
            {
                self.deltas += 1;
                for &n in nodes {
                    for k in net.neighbours(n as usize) {
                        let t = net.adj_throat[k];
                        if t == NO_THROAT || !phase.meniscus_throats.contains(t) {
                            continue;
                        }
                        let q = phase.throat_flux(net, t as usize);
                        let c = self.clusters.label(t as usize) as usize;
                        let old = self.counted[t as usize];
                        self.rate[c] += q - old;
                        self.carriers[c] =
                            self.carriers[c] + (q != 0.0) as u32 - (old != 0.0) as u32;
                        self.counted[t as usize] = q;
                    }
                }
            }
            _ => {
                for &c in self.live.as_slice() {
                    self.rate[c as usize] = 0.0;
                    self.carriers[c as usize] = 0;
                }
                for &t in phase.meniscus_throats.as_slice() {
                    let q = phase.throat_flux(net, t as usize);
                    self.counted[t as usize] = q;
                    let c = self.clusters.label(t as usize) as usize;
                    self.rate[c] += q;
                    self.carriers[c] += (q != 0.0) as u32;
                }
                self.recount = false;
                self.deltas = 0;
            }
        }
        out.clear();
        for i in 0..self.live.len() {
            let c = self.live.as_slice()[i];
            if self.carriers[c as usize] == 0 {
                self.rate[c as usize] = 0.0;
            }
            let rate = self.rate[c as usize];
            if rate > 0.0
                && let Some(t) = self.invader(phase, c)
            {
                out.push((t, rate));
            }
        }
        Ok(())
    }

    fn on_emptied(&mut self, net: &Network, phase: &Phase, t: usize, changed: &Emptied) {
        let c = self.clusters.label(t);
        self.rate[c as usize] -= self.counted[t];
        self.carriers[c as usize] -= (self.counted[t] != 0.0) as u32;
        self.counted[t] = 0.0;
        match self.clusters.on_emptied(net, phase, t, &changed.newly_gas) {
            Change::Same(_) => {}
            Change::Vanished(c) => {
                self.live.remove(c);
                self.heap[c as usize] = BinaryHeap::new();
            }
            Change::Split(_) => {
                // The split-off pieces take their throats' counted shares
                // with them; the part that kept label c keeps the rest. A
                // piece is a completed search, so this costs no more than
                // the relabelling did (a full recount would be O(front)
                // per split).
                for i in 0..self.clusters.new_pieces().len() {
                    let p = self.clusters.new_pieces()[i];
                    self.ensure_label(p);
                    self.live.insert(p);
                    let (mut moved, mut carriers) = (0.0, 0);
                    for j in 0..self.clusters.piece_throats(i).len() {
                        let s = self.clusters.piece_throats(i)[j];
                        moved += self.counted[s as usize];
                        carriers += (self.counted[s as usize] != 0.0) as u32;
                        if phase.meniscus_throats.contains(s) {
                            self.push(net, s);
                        }
                    }
                    self.rate[p as usize] = moved;
                    self.rate[c as usize] -= moved;
                    self.carriers[p as usize] = carriers;
                    self.carriers[c as usize] -= carriers;
                }
            }
        }
        // Throats at nodes that just turned gas now touch gas.
        for &n in &changed.newly_gas {
            for k in net.neighbours(n as usize) {
                let s = net.adj_throat[k];
                if s != NO_THROAT && phase.wet[s as usize] {
                    self.push(net, s);
                }
            }
        }
    }

    fn cluster_count(&self) -> u32 {
        self.clusters.count()
    }

    fn effects(&self) -> Vec<EffectCounter> {
        vec![EffectCounter {
            name: CLUSTER_LABELLING.into(),
            enabled: true,
            work: self.clusters.work,
            time_s: self.clusters.time_s,
        }]
    }
}
