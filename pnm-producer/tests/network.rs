//! Geometry and numbering of the dual lattice (docs/architecture.md, Geometry).

use std::collections::HashSet;
use std::f64::consts::FRAC_1_SQRT_2;

use pnm_producer::Scene;
use pnm_producer::forces::Incidence;
use pnm_producer::network::{Network, ThroatAxis, bl_link_count, draw_radii};

fn net(p: [u32; 3]) -> Network {
    let mut s = Scene::default();
    s.lattice.particles = p;
    Network::build(&s).unwrap()
}

#[test]
fn counts_match_the_paper_networks() {
    // (particles, bonds, pore nodes, throats incl. surface, surface throats)
    for (p, counts) in [
        ([5, 5, 10], (250, 625, 144, 360, 16)),
        ([10, 10, 20], (2000, 5500, 1539, 4275, 81)),
    ] {
        let n = net(p);
        assert_eq!(n.particle_count(), counts.0, "{p:?} particles");
        assert_eq!(n.bond_count(), counts.1, "{p:?} bonds");
        assert_eq!(n.cell_count, counts.2, "{p:?} pore nodes");
        assert_eq!(n.throat_count, counts.3, "{p:?} throats");
        assert_eq!(n.surface_throat_count(), counts.4, "{p:?} surface throats");
    }
}

#[test]
fn throats_join_face_neighbours_and_surface_throats_reach_layer_zero() {
    let n = net([4, 5, 6]);
    let mut pairs = HashSet::new();
    for t in 0..n.throat_count {
        let [a, b] = n.throat_nodes[t].map(|x| x as usize);
        assert!(pairs.insert((a, b)), "throat {t} duplicates a pair");
        assert!(a < b);
        let pa = n.node_position_m(a);
        let pb = n.node_position_m(b);
        let d: Vec<f64> = (0..3).map(|k| (pb[k] - pa[k]) / n.pore_length_m).collect();
        let axis = n.throat_axis(t);
        let expect = match axis {
            ThroatAxis::X => [1.0, 0.0, 0.0],
            ThroatAxis::Y => [0.0, 1.0, 0.0],
            ThroatAxis::Z | ThroatAxis::Surface => [0.0, 0.0, 1.0],
        };
        for k in 0..3 {
            assert!(
                (d[k] - expect[k]).abs() < 1e-12,
                "throat {t} {axis:?}: {d:?}"
            );
        }
        assert_eq!(axis == ThroatAxis::Surface, n.is_bl_node(b));
        if axis == ThroatAxis::Surface {
            assert_eq!(n.bl_layer(b), Some(0));
            assert_eq!(
                n.cell_coords(a)[2],
                n.cells[2] - 1,
                "surface throat from a top cell"
            );
        }
        // The face centre is the throat's midpoint.
        let c = n.face_centre_m(t);
        for k in 0..3 {
            assert!((c[k] - 0.5 * (pa[k] + pb[k])).abs() < 1e-18);
        }
    }
    // Walls: a network node on the side/bottom has fewer than 6 throats.
    let mut degree = vec![0; n.node_count];
    for t in 0..n.throat_count {
        for x in n.throat_nodes[t] {
            degree[x as usize] += 1;
        }
    }
    let corner_bottom = 0;
    assert_eq!(degree[corner_bottom], 3);
}

#[test]
fn incidence_vectors_are_unit_face_diagonals() {
    for p in [[5, 5, 10], [3, 4, 2], [2, 2, 2]] {
        let n = net(p);
        let inc = Incidence::build(&n);
        let px = p.map(|v| v as usize);
        for k in 0..px[2] {
            for j in 0..px[1] {
                for i in 0..px[0] {
                    let id = n.particle_index([i, j, k]);
                    let faces = inc.faces(id);
                    assert!(faces.len() <= 12);
                    let interior = (1..px[0] - 1).contains(&i)
                        && (1..px[1] - 1).contains(&j)
                        && (1..px[2] - 1).contains(&k);
                    if interior {
                        assert_eq!(faces.len(), 12, "interior particle {id} has 12 faces");
                    }
                    let mut seen = HashSet::new();
                    for f in faces {
                        let d = inc.direction[f];
                        let zeros = d.iter().filter(|&&c| c == 0.0).count();
                        let diag = d.iter().filter(|&&c| c.abs() == FRAC_1_SQRT_2).count();
                        assert_eq!((zeros, diag), (1, 2), "{d:?}");
                        let norm = d.iter().map(|c| c * c).sum::<f64>();
                        assert!((norm - 1.0).abs() < 1e-15);
                        // Direction really points from the particle to the face centre.
                        let c = n.face_centre_m(inc.throat[f] as usize);
                        let x = [i, j, k].map(|v| v as f64 * n.pore_length_m);
                        let r: Vec<f64> = (0..3).map(|a| c[a] - x[a]).collect();
                        let rn = r.iter().map(|v| v * v).sum::<f64>().sqrt();
                        for a in 0..3 {
                            assert!((r[a] / rn - d[a]).abs() < 1e-12);
                        }
                        assert!(seen.insert(inc.throat[f]), "face listed twice");
                    }
                }
            }
        }
    }
}

#[test]
fn same_seed_same_radii_other_seed_different_and_truncated() {
    let a = draw_radii(5000, 7, 103e-9, 1e-9, 3.0);
    let b = draw_radii(5000, 7, 103e-9, 1e-9, 3.0);
    let c = draw_radii(5000, 8, 103e-9, 1e-9, 3.0);
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(a.iter().all(|&r| (r - 103e-9).abs() <= 3e-9));
    let mean = a.iter().sum::<f64>() / a.len() as f64;
    let var = a.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / a.len() as f64;
    assert!((mean - 103e-9).abs() < 0.1e-9, "mean {mean}");
    // A normal truncated at ±3σ keeps 98.7 % of its variance.
    assert!(
        (var.sqrt() - 0.987e-9).abs() < 0.05e-9,
        "std {}",
        var.sqrt()
    );
    // std = 0: every radius is the mean.
    assert!(draw_radii(10, 1, 5e-8, 0.0, 3.0).iter().all(|&r| r == 5e-8));
}

#[test]
fn radii_file_replaces_the_draw_and_bad_files_name_the_line() {
    let dir = std::env::temp_dir().join(format!("pnm-radii-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let n0 = net([3, 3, 3]);
    let count = n0.throat_count;
    let good: String = (0..count)
        .map(|t| format!("{:e}\n", 5e-8 + t as f64 * 1e-10))
        .collect();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let mut s = Scene::default();
    s.lattice.particles = [3, 3, 3];
    s.network.radii_file = Some(write("good.txt", &format!("# measured\n\n{good}")));
    let n = Network::build(&s).unwrap();
    assert_eq!(n.throat_radius_m[0], 5e-8);
    assert_eq!(
        n.throat_radius_m[count - 1],
        5e-8 + (count - 1) as f64 * 1e-10
    );

    let cases = [
        (
            "short.txt",
            "1e-7\n".repeat(count - 1),
            format!("holds {} radii, the network has {count}", count - 1),
        ),
        (
            "long.txt",
            "1e-7\n".repeat(count + 1),
            format!("holds {} radii", count + 1),
        ),
        (
            "nan.txt",
            format!("1e-7\nabc\n{}", "1e-7\n".repeat(count)),
            "line 2: `abc` is not a number".into(),
        ),
        (
            "neg.txt",
            format!("1e-7\n1e-7\n-3e-8\n{}", "1e-7\n".repeat(count)),
            "line 3: radius -3e-8".into(),
        ),
        (
            "zero.txt",
            format!("0\n{}", "1e-7\n".repeat(count)),
            "line 1: radius 0".into(),
        ),
        (
            "wide.txt",
            format!("3e-7\n{}", "1e-7\n".repeat(count)),
            "line 1: radius 3e-7 m is outside".into(),
        ),
    ];
    for (name, text, expect) in cases {
        s.network.radii_file = Some(write(name, &text));
        let err = Network::build(&s).unwrap_err().to_string();
        assert!(err.contains(&expect), "{name}: {err}");
        assert!(err.contains(name), "{name}: error names the file: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn boundary_layer_links_cover_exactly_b() {
    assert_eq!(bl_link_count(5e-6, 5e-7), 10);
    assert_eq!(bl_link_count(5e-6 * (1.0 + 1e-12), 5e-7), 10);
    assert_eq!(bl_link_count(4.3e-6, 5e-7), 9);
    assert_eq!(bl_link_count(1e-7, 5e-7), 1);
    let mut s = Scene::default();
    s.boundary_layer.thickness_m = 4.3e-6;
    let n = Network::build(&s).unwrap();
    assert_eq!(n.bl_layers, 9);
    let total = (n.bl_layers - 1) as f64 * n.pore_length_m + n.bl_top_link_m;
    assert!((total - 4.3e-6).abs() < 1e-18);
    assert!(n.bl_top_link_m > 0.0 && n.bl_top_link_m <= n.pore_length_m);
}
