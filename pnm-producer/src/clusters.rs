//! Liquid clusters: throats holding liquid, connected only through *liquid*
//! nodes. A gas node separates the liquid in the throats
//! around it, so a cluster can only split when one of its nodes turns gas,
//! i.e. when one of its throats empties.
//!
//! After an emptying only the cluster of that throat is examined: one
//! breadth-first search starts from each liquid throat at the nodes that
//! just turned gas, the searches advance in lock step and merge when they
//! meet. The search stops as soon as all have met (no split) or all but
//! one group have run dry (each dry group is a new cluster; the last one
//! keeps the old label without being walked). The work is thus bounded by
//! the size of the smaller pieces, not of the cluster.

use std::time::Instant;

use crate::network::{NO_THROAT, Network};
use crate::phase::{NodeState, Phase};

/// What an emptying did to the cluster of the emptied throat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// The cluster lives on unsplit (it may have shrunk).
    Same(u32),
    /// The throat was the cluster's last: the label is gone.
    Vanished(u32),
    /// The cluster kept its label for one piece; the others are in
    /// [`Clusters::new_pieces`].
    Split(u32),
}

/// Label of a throat that holds no liquid.
pub const NO_CLUSTER: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub struct Clusters {
    label: Vec<u32>,
    next_id: u32,
    live: u32,
    stamp: Vec<u32>,
    owner: Vec<u32>,
    epoch: u32,
    pieces: Vec<u32>,
    piece_throats: Vec<Vec<u32>>,
    /// Throats visited by labelling and split searches.
    pub work: u64,
    pub time_s: f64,
}

/// Liquid throats adjacent to `x` through its liquid end nodes.
fn for_each_liquid_neighbour(net: &Network, phase: &Phase, x: usize, mut f: impl FnMut(u32)) {
    for n in net.throat_nodes[x] {
        let n = n as usize;
        if phase.state[n] != NodeState::Liquid {
            continue;
        }
        for k in net.neighbours(n) {
            let s = net.adj_throat[k];
            if s != NO_THROAT && s as usize != x && phase.wet[s as usize] {
                f(s);
            }
        }
    }
}

impl Clusters {
    /// Labels every liquid throat from scratch.
    pub fn label_all(net: &Network, phase: &Phase) -> Self {
        let t0 = Instant::now();
        let labels = brute_force_labels(net, phase);
        let live = labels
            .iter()
            .filter(|&&l| l != NO_CLUSTER)
            .map(|&l| l + 1)
            .max()
            .unwrap_or(0);
        Self {
            work: phase.liquid_throats as u64,
            label: labels,
            next_id: live,
            live,
            stamp: vec![0; net.throat_count],
            owner: vec![0; net.throat_count],
            epoch: 0,
            pieces: Vec::new(),
            piece_throats: Vec::new(),
            time_s: t0.elapsed().as_secs_f64(),
        }
    }

    pub fn label(&self, t: usize) -> u32 {
        self.label[t]
    }

    pub fn labels(&self) -> &[u32] {
        &self.label
    }

    /// Clusters holding liquid.
    pub fn count(&self) -> u32 {
        self.live
    }

    /// Upper bound of the labels in use (for per-cluster arrays).
    pub fn id_bound(&self) -> usize {
        self.next_id as usize
    }

    /// Updates the labels after throat `t` emptied; `newly_gas` are its end
    /// nodes that turned gas in that emptying. `phase` is already updated.
    pub fn on_emptied(
        &mut self,
        net: &Network,
        phase: &Phase,
        t: usize,
        newly_gas: &[u32],
    ) -> Change {
        let t0 = Instant::now();
        let old = self.label[t];
        self.label[t] = NO_CLUSTER;
        self.pieces.clear();
        self.piece_throats.clear();
        let mut seeds: Vec<u32> = Vec::new();
        for &n in newly_gas {
            for k in net.neighbours(n as usize) {
                let s = net.adj_throat[k];
                if s != NO_THROAT && phase.wet[s as usize] {
                    debug_assert_eq!(self.label[s as usize], old);
                    seeds.push(s);
                }
            }
        }
        let change = if seeds.is_empty() {
            // t touched no other liquid through a liquid node: it was alone.
            self.live -= 1;
            Change::Vanished(old)
        } else if seeds.len() > 1 {
            self.split(net, phase, &seeds);
            if self.pieces.is_empty() {
                Change::Same(old)
            } else {
                Change::Split(old)
            }
        } else {
            Change::Same(old)
        };
        self.time_s += t0.elapsed().as_secs_f64();
        change
    }

    /// Clusters split off by the last [`Clusters::on_emptied`]: their labels
    /// and, for each, its throats (`piece_throats(i)`).
    pub fn new_pieces(&self) -> &[u32] {
        &self.pieces
    }

    pub fn piece_throats(&self, i: usize) -> &[u32] {
        &self.piece_throats[i]
    }

    fn split(&mut self, net: &Network, phase: &Phase, seeds: &[u32]) {
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.fill(0);
            self.epoch = 1;
        }
        let k = seeds.len();
        let mut group: Vec<usize> = (0..k).collect();
        fn find(g: &mut [usize], mut x: usize) -> usize {
            while g[x] != x {
                g[x] = g[g[x]];
                x = g[x];
            }
            x
        }
        // Each search's queue doubles as its visited list.
        let mut queue: Vec<Vec<u32>> = seeds.iter().map(|&s| vec![s]).collect();
        let mut head = vec![0usize; k];
        let mut fresh: Vec<u32> = Vec::new();
        let mut met: Vec<usize> = Vec::new();
        for (i, &s) in seeds.iter().enumerate() {
            self.stamp[s as usize] = self.epoch;
            self.owner[s as usize] = i as u32;
        }
        loop {
            let mut roots: Vec<usize> = (0..k).map(|i| find(&mut group, i)).collect();
            roots.sort_unstable();
            roots.dedup();
            if roots.len() == 1 {
                return;
            }
            let mut open: Vec<usize> = (0..k)
                .filter(|&i| head[i] < queue[i].len())
                .map(|i| find(&mut group, i))
                .collect();
            open.sort_unstable();
            open.dedup();
            if open.len() <= 1 {
                // Every group but (at most) one is complete: those are the
                // new clusters. The open group, or else the largest, keeps
                // the old label.
                let size = |r: usize, group: &mut [usize], queue: &[Vec<u32>]| -> usize {
                    (0..k)
                        .filter(|&i| find(group, i) == r)
                        .map(|i| queue[i].len())
                        .sum()
                };
                let keep = match open.first() {
                    Some(&r) => r,
                    None => {
                        let mut best = roots[0];
                        let mut best_size = size(best, &mut group, &queue);
                        for &r in &roots[1..] {
                            let s = size(r, &mut group, &queue);
                            if s > best_size {
                                best = r;
                                best_size = s;
                            }
                        }
                        best
                    }
                };
                for &r in &roots {
                    if r == keep {
                        continue;
                    }
                    let id = self.next_id;
                    self.next_id += 1;
                    self.live += 1;
                    let mut members = Vec::new();
                    for (i, q) in queue.iter().enumerate() {
                        if find(&mut group, i) == r {
                            for &x in q {
                                self.label[x as usize] = id;
                            }
                            members.extend_from_slice(q);
                        }
                    }
                    self.pieces.push(id);
                    self.piece_throats.push(members);
                }
                return;
            }
            for i in 0..k {
                if head[i] >= queue[i].len() {
                    continue;
                }
                let x = queue[i][head[i]] as usize;
                head[i] += 1;
                self.work += 1;
                let (epoch, stamp, owner) = (self.epoch, &mut self.stamp, &mut self.owner);
                fresh.clear();
                met.clear();
                for_each_liquid_neighbour(net, phase, x, |y| {
                    let y = y as usize;
                    if stamp[y] != epoch {
                        stamp[y] = epoch;
                        owner[y] = i as u32;
                        fresh.push(y as u32);
                    } else if owner[y] as usize != i {
                        met.push(owner[y] as usize);
                    }
                });
                queue[i].extend_from_slice(&fresh);
                for &j in &met {
                    let (ri, rj) = (find(&mut group, i), find(&mut group, j));
                    if ri != rj {
                        group[ri.max(rj)] = ri.min(rj);
                    }
                }
            }
        }
    }
}

/// Labels every liquid throat by a full search (the reference the
/// incremental update is tested against; also the initial labelling).
pub fn brute_force_labels(net: &Network, phase: &Phase) -> Vec<u32> {
    let mut label = vec![NO_CLUSTER; net.throat_count];
    let mut next = 0;
    let mut stack = Vec::new();
    for t in 0..net.throat_count {
        if !phase.wet[t] || label[t] != NO_CLUSTER {
            continue;
        }
        label[t] = next;
        stack.push(t as u32);
        while let Some(x) = stack.pop() {
            for_each_liquid_neighbour(net, phase, x as usize, |y| {
                if label[y as usize] == NO_CLUSTER {
                    label[y as usize] = next;
                    stack.push(y);
                }
            });
        }
        next += 1;
    }
    label
}
