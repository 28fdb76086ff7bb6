//! Incremental cluster labelling against a full relabel.

use std::collections::HashMap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha12Rng;

use pnm_producer::Scene;
use pnm_producer::clusters::{Clusters, NO_CLUSTER, brute_force_labels};
use pnm_producer::network::Network;
use pnm_producer::phase::{Emptied, NodeState, Phase};

/// Same partition up to renaming, in both directions.
fn same_partition(a: &[u32], b: &[u32]) -> Result<usize, String> {
    let mut ab = HashMap::new();
    let mut ba = HashMap::new();
    for (t, (&x, &y)) in a.iter().zip(b).enumerate() {
        if (x == NO_CLUSTER) != (y == NO_CLUSTER) {
            return Err(format!("throat {t}: liquid in one labelling only"));
        }
        if x == NO_CLUSTER {
            continue;
        }
        if *ab.entry(x).or_insert(y) != y || *ba.entry(y).or_insert(x) != x {
            return Err(format!("throat {t}: label {x} vs {y} breaks the bijection"));
        }
    }
    Ok(ab.len())
}

fn check_sequence(p: [u32; 3], seed: u64, bias_top: bool) -> usize {
    let mut s = Scene::default();
    s.lattice.particles = p;
    let net = Network::build(&s).unwrap();
    let mut phase = Phase::saturated(&net, 1000.0);
    let mut clusters = Clusters::label_all(&net, &phase);
    assert_eq!(clusters.count(), 1);
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    let mut wet: Vec<usize> = (0..net.throat_count).collect();
    let mut ch = Emptied::default();
    let mut max_clusters = 0;
    while !wet.is_empty() {
        // Either any liquid throat, or (drying-like) one touching gas.
        let k = if bias_top {
            let touching: Vec<usize> = (0..wet.len())
                .filter(|&i| {
                    net.throat_nodes[wet[i]]
                        .iter()
                        .any(|&n| phase.state[n as usize] != NodeState::Liquid)
                })
                .collect();
            if touching.is_empty() {
                rng.random_range(0..wet.len())
            } else {
                touching[rng.random_range(0..touching.len())]
            }
        } else {
            rng.random_range(0..wet.len())
        };
        let t = wet.swap_remove(k);
        ch.clear();
        phase.empty_throat(&net, t, &mut ch);
        clusters.on_emptied(&net, &phase, t, &ch.newly_gas);
        let reference = brute_force_labels(&net, &phase);
        let n = same_partition(clusters.labels(), &reference)
            .unwrap_or_else(|e| panic!("{p:?} seed {seed} after emptying {t}: {e}"));
        assert_eq!(clusters.count() as usize, n, "cluster count");
        max_clusters = max_clusters.max(n);
    }
    assert_eq!(clusters.count(), 0);
    assert!(
        max_clusters > 1,
        "the sequence should split clusters ({max_clusters})"
    );
    max_clusters
}

#[test]
fn incremental_labels_equal_brute_force_on_random_emptyings() {
    for seed in 0..6 {
        assert!(check_sequence([5, 5, 6], seed, false) > 5);
    }
    check_sequence([6, 4, 2], 11, false);
    check_sequence([2, 2, 7], 12, false);
}

#[test]
fn incremental_labels_equal_brute_force_on_invasion_like_emptyings() {
    for seed in 0..6 {
        assert!(check_sequence([5, 6, 7], 100 + seed, true) > 5);
    }
}

#[test]
fn gas_node_separates_clusters() {
    // Two throats meeting only at a gas node are different clusters.
    let mut s = Scene::default();
    s.lattice.particles = [4, 2, 2];
    let net = Network::build(&s).unwrap();
    // Cells (0,0,0)-(1,0,0)-(2,0,0): throats 0 and 1 along x, surface throats 2..4.
    assert_eq!(net.throat_count, 5);
    let mut phase = Phase::saturated(&net, 1000.0);
    let mut c = Clusters::label_all(&net, &phase);
    let mut ch = Emptied::default();
    // Empty the surface throat above the middle cell: it turns gas.
    let middle_surface = net.first_surface_throat() + 1;
    phase.empty_throat(&net, middle_surface, &mut ch);
    c.on_emptied(&net, &phase, middle_surface, &ch.newly_gas);
    assert_eq!(
        c.count(),
        2,
        "the x-throats on either side of the gas node split"
    );
    assert_ne!(c.label(0), c.label(1));
}
