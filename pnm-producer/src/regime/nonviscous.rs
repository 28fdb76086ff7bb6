//! Nonviscous liquid (capillary pumping, invasion percolation): a cluster's
//! liquid pressure is uniform, so the whole evaporation of the cluster is
//! drawn from one throat, the one among its gas-touching throats with the
//! lowest entry pressure 2σ/r, i.e. the largest radius. Ties go to the
//! lower throat index, so equal radii (std = 0) stay deterministic. A
//! partly drained throat can lose that role when a split exposes a wider
//! one; it then keeps its liquid until it is the widest again.

use protocol::EffectCounter;

use super::{CLUSTER_LABELLING, Regime};
use crate::clusters::Clusters;
use crate::network::Network;
use crate::phase::{Emptied, Phase};

pub struct Nonviscous {
    clusters: Clusters,
    /// Per cluster label: summed flux and the invasion throat (scratch).
    rate: Vec<f64>,
    invader: Vec<u32>,
    touched: Vec<u32>,
}

impl Nonviscous {
    pub fn new(net: &Network, phase: &Phase) -> Self {
        Self {
            clusters: Clusters::label_all(net, phase),
            rate: Vec::new(),
            invader: Vec::new(),
            touched: Vec::new(),
        }
    }

    pub fn clusters(&self) -> &Clusters {
        &self.clusters
    }
}

impl Regime for Nonviscous {
    fn name(&self) -> &'static str {
        "nonviscous"
    }

    fn rates(&mut self, net: &Network, phase: &Phase, out: &mut Vec<(u32, f64)>) {
        out.clear();
        let bound = self.clusters.id_bound();
        if self.rate.len() < bound {
            self.rate.resize(bound, 0.0);
            self.invader.resize(bound, u32::MAX);
        }
        self.touched.clear();
        let r = &net.throat_radius_m;
        for &t in phase.meniscus_throats.as_slice() {
            let c = self.clusters.label(t as usize) as usize;
            let best = self.invader[c];
            if best == u32::MAX {
                self.touched.push(c as u32);
                self.invader[c] = t;
                self.rate[c] = 0.0;
            } else {
                let (rb, rt) = (r[best as usize], r[t as usize]);
                if rt > rb || (rt == rb && t < best) {
                    self.invader[c] = t;
                }
            }
            self.rate[c] += phase.throat_flux(net, t as usize);
        }
        for &c in &self.touched {
            let c = c as usize;
            if self.rate[c] > 0.0 {
                out.push((self.invader[c], self.rate[c]));
            }
            self.invader[c] = u32::MAX;
        }
    }

    fn on_emptied(&mut self, net: &Network, phase: &Phase, t: usize, changed: &Emptied) {
        self.clusters.on_emptied(net, phase, t, &changed.newly_gas);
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
