//! Where the liquid is: the liquid mass of every throat, the state of every
//! node (paper Fig. 1) and the menisci, plus the split of each
//! meniscus node's vapour flux among the liquid throats it touches.
//!
//! Node states: *liquid* until the first of its throats has emptied;
//! then *meniscus* (gas at p_v*) while it still touches a liquid throat;
//! then *dry* (an unknown of the vapour problem). Boundary-layer nodes are
//! never liquid: layer 0 is a meniscus while the surface throat below it
//! holds liquid, every other layer is dry from the start.
//!
//! Flux split: a meniscus node's evaporation is shared among its liquid
//! throats in proportion to their cross-sections πr² (the interface areas
//! the vapour leaves from). A throat whose two ends are menisci receives a
//! share from each. The shares of a node sum to its flux, so the split
//! conserves mass exactly (up to round-off).

use crate::network::{NO_THROAT, Network};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeState {
    Liquid,
    Meniscus,
    Dry,
}

/// A set of small integers with O(1) insert/remove and a deterministic
/// iteration order (insertion order, disturbed only by swap-removal).
#[derive(Debug, Clone, Default)]
pub struct IndexSet {
    items: Vec<u32>,
    pos: Vec<u32>,
}

const ABSENT: u32 = u32::MAX;

impl IndexSet {
    pub fn new(universe: usize) -> Self {
        Self {
            items: Vec::new(),
            pos: vec![ABSENT; universe],
        }
    }
    pub fn insert(&mut self, x: u32) {
        if self.pos[x as usize] == ABSENT {
            self.pos[x as usize] = self.items.len() as u32;
            self.items.push(x);
        }
    }
    pub fn remove(&mut self, x: u32) {
        let p = self.pos[x as usize];
        if p != ABSENT {
            let last = *self.items.last().unwrap_or(&x);
            self.items.swap_remove(p as usize);
            if last != x {
                self.pos[last as usize] = p;
            }
            self.pos[x as usize] = ABSENT;
        }
    }
    pub fn contains(&self, x: u32) -> bool {
        self.pos[x as usize] != ABSENT
    }
    pub fn as_slice(&self) -> &[u32] {
        &self.items
    }
    pub fn len(&self) -> usize {
        self.items.len()
    }
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

#[derive(Debug, Clone)]
pub struct Phase {
    /// Liquid left in each throat \[kg\].
    pub mass_kg: Vec<f64>,
    pub full_mass_kg: Vec<f64>,
    /// Holds liquid (cleared only by [`Phase::empty_throat`], so a throat
    /// whose mass just reached zero still counts until it is processed).
    pub wet: Vec<bool>,
    pub initial_mass_kg: f64,
    pub state: Vec<NodeState>,
    /// Throats holding liquid at each node.
    pub liquid_degree: Vec<u32>,
    /// Nodes in the meniscus state.
    pub menisci: IndexSet,
    /// Liquid throats with at least one gas end.
    pub meniscus_throats: IndexSet,
    pub liquid_throats: usize,
    pub wet_surface_throats: usize,
    /// Vapour flux leaving each meniscus node [kg/s] (valid for menisci).
    pub node_flux_kg_s: Vec<f64>,
    /// Flux per unit split weight, q_n / Σ r², of each meniscus node; 0 for
    /// every other node, so a throat's share needs no state test.
    flux_per_weight: Vec<f64>,
    first_surface: usize,
    /// Split weights r² (the π cancels).
    weight: Vec<f64>,
}

/// Nodes whose state changed when a throat emptied.
#[derive(Debug, Default, Clone)]
pub struct Emptied {
    /// Liquid → gas (meniscus or dry).
    pub newly_gas: Vec<u32>,
    /// Became dry (new unknowns of the vapour problem).
    pub newly_dry: Vec<u32>,
}

impl Emptied {
    pub fn clear(&mut self) {
        self.newly_gas.clear();
        self.newly_dry.clear();
    }
}

impl Phase {
    /// Fully saturated network.
    pub fn saturated(net: &Network, density_kg_m3: f64) -> Self {
        let full: Vec<f64> = (0..net.throat_count)
            .map(|t| density_kg_m3 * net.throat_volume_m3(t))
            .collect();
        let initial = full.iter().sum();
        let mut state = vec![NodeState::Liquid; net.node_count];
        let mut liquid_degree = vec![0u32; net.node_count];
        for &[a, b] in &net.throat_nodes {
            liquid_degree[a as usize] += 1;
            liquid_degree[b as usize] += 1;
        }
        let mut menisci = IndexSet::new(net.node_count);
        let mut meniscus_throats = IndexSet::new(net.throat_count);
        for (n, s) in state.iter_mut().enumerate().skip(net.cell_count) {
            if net.bl_layer(n) == Some(0) {
                *s = NodeState::Meniscus;
                menisci.insert(n as u32);
            } else {
                *s = NodeState::Dry;
            }
        }
        for t in net.first_surface_throat()..net.throat_count {
            meniscus_throats.insert(t as u32);
        }
        Self {
            mass_kg: full.clone(),
            wet: vec![true; net.throat_count],
            full_mass_kg: full,
            initial_mass_kg: initial,
            state,
            liquid_degree,
            menisci,
            meniscus_throats,
            liquid_throats: net.throat_count,
            wet_surface_throats: net.surface_throat_count(),
            node_flux_kg_s: vec![0.0; net.node_count],
            flux_per_weight: vec![0.0; net.node_count],
            first_surface: net.first_surface_throat(),
            weight: net.throat_radius_m.iter().map(|r| r * r).collect(),
        }
    }

    pub fn saturation_of(&self, t: usize) -> f64 {
        self.mass_kg[t] / self.full_mass_kg[t]
    }

    pub fn remaining_mass_kg(&self) -> f64 {
        self.mass_kg.iter().sum()
    }

    pub fn saturation(&self) -> f64 {
        self.remaining_mass_kg() / self.initial_mass_kg
    }

    /// Marks throat `t` empty and updates its end nodes; the node changes
    /// are appended to `out`.
    pub fn empty_throat(&mut self, net: &Network, t: usize, out: &mut Emptied) {
        debug_assert!(self.wet[t], "throat {t} emptied twice");
        self.wet[t] = false;
        self.mass_kg[t] = 0.0;
        self.liquid_throats -= 1;
        self.meniscus_throats.remove(t as u32);
        if t >= self.first_surface {
            self.wet_surface_throats -= 1;
        }
        for n in net.throat_nodes[t] {
            let n = n as usize;
            self.liquid_degree[n] -= 1;
            match self.state[n] {
                NodeState::Liquid => {
                    out.newly_gas.push(n as u32);
                    if self.liquid_degree[n] > 0 {
                        self.state[n] = NodeState::Meniscus;
                        self.menisci.insert(n as u32);
                        for k in net.neighbours(n) {
                            let s = net.adj_throat[k];
                            if s != NO_THROAT && self.wet[s as usize] {
                                self.meniscus_throats.insert(s);
                            }
                        }
                    } else {
                        self.state[n] = NodeState::Dry;
                        out.newly_dry.push(n as u32);
                    }
                }
                NodeState::Meniscus => {
                    if self.liquid_degree[n] == 0 {
                        self.state[n] = NodeState::Dry;
                        self.flux_per_weight[n] = 0.0;
                        self.node_flux_kg_s[n] = 0.0;
                        self.menisci.remove(n as u32);
                        out.newly_dry.push(n as u32);
                    }
                }
                NodeState::Dry => {
                    debug_assert!(false, "dry node {n} touched a liquid throat {t}");
                }
            }
        }
    }

    /// Updates the vapour flux leaving meniscus nodes from the field `u`
    /// (Φ − Φ*, zero off the unknowns): every meniscus (`all`), or only
    /// those of `nodes` (the caller knows which can have changed). Returns
    /// the total evaporation rate [kg/s].
    pub fn refresh_fluxes(
        &mut self,
        net: &Network,
        u: &[f64],
        u_far: f64,
        all: bool,
        nodes: &[u32],
    ) -> f64 {
        if all {
            for i in 0..self.menisci.len() {
                let n = self.menisci.as_slice()[i] as usize;
                self.update_node(net, u, u_far, n);
            }
        } else {
            for &n in nodes {
                if self.state[n as usize] == NodeState::Meniscus {
                    self.update_node(net, u, u_far, n as usize);
                }
            }
        }
        self.menisci
            .as_slice()
            .iter()
            .map(|&n| self.node_flux_kg_s[n as usize])
            .sum()
    }

    fn update_node(&mut self, net: &Network, u: &[f64], u_far: f64, n: usize) {
        // Neighbours across liquid throats and other menisci sit at Φ*
        // (u = 0), so summing over every link is exact.
        let mut q = net.far_conductance[n] * u_far;
        let mut wsum = 0.0;
        for k in net.neighbours(n) {
            q += net.adj_conductance[k] * u[net.adj_node[k] as usize];
            let s = net.adj_throat[k];
            if s != NO_THROAT && self.wet[s as usize] {
                wsum += self.weight[s as usize];
            }
        }
        self.node_flux_kg_s[n] = q;
        self.flux_per_weight[n] = if wsum > 0.0 { q / wsum } else { 0.0 };
    }

    /// Flux share of a meniscus throat [kg/s]: from each of its meniscus
    /// ends, that node's flux times r²/Σr² over the node's liquid throats.
    #[inline]
    pub fn throat_flux(&self, net: &Network, t: usize) -> f64 {
        let [a, b] = net.throat_nodes[t];
        self.weight[t] * (self.flux_per_weight[a as usize] + self.flux_per_weight[b as usize])
    }
}
