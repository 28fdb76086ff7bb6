//! ParaView export: the written files parse as XML, hold the counts the
//! lattice and network imply, and carry the rebuilt forces, snapshot
//! displacements, break flags and throat saturations.

mod common;

use std::path::Path;

use common::*;
use inspect::Recording;
use inspect::paraview::export;

struct Piece {
    points: usize,
    verts: usize,
    lines: usize,
    /// (Name, values) of every DataArray.
    arrays: Vec<(String, Vec<f64>)>,
}

impl Piece {
    fn array(&self, name: &str) -> &[f64] {
        &self
            .arrays
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no array {name}"))
            .1
    }
}

fn read_vtp(path: &Path) -> Piece {
    let text = std::fs::read_to_string(path).unwrap();
    let doc =
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let root = doc.root_element();
    assert_eq!(root.attribute("type"), Some("PolyData"));
    let piece = root
        .descendants()
        .find(|n| n.has_tag_name("Piece"))
        .unwrap();
    let num = |a: &str| piece.attribute(a).unwrap().parse::<usize>().unwrap();
    let arrays = root
        .descendants()
        .filter(|n| n.has_tag_name("DataArray"))
        .map(|n| {
            let values = n
                .text()
                .unwrap_or("")
                .split_whitespace()
                .map(|v| v.parse::<f64>().unwrap())
                .collect();
            let name = n.attribute("Name").unwrap_or("");
            // Cell connectivity is named after its cell kind.
            let parent = n.parent_element().unwrap().tag_name().name();
            let name = match parent {
                "Verts" | "Lines" => format!("{parent}/{name}"),
                _ => name.to_string(),
            };
            (name, values)
        })
        .collect();
    Piece {
        points: num("NumberOfPoints"),
        verts: num("NumberOfVerts"),
        lines: num("NumberOfLines"),
        arrays,
    }
}

#[test]
fn export_writes_a_time_series_with_the_right_counts_and_values() {
    let dir = temp_dir("vtk");
    let rec_path = dir.join("run.mcap");
    write(&rec_path, &full_messages());
    let rec = Recording::open(&rec_path).unwrap();
    let out = dir.join("vtk");
    let report = export(&rec, &out, 4).unwrap();
    // Frames 0, 4, …, 28 and the last (29); three parts each.
    let frames: Vec<u64> = (0..FRAMES).step_by(4).chain([FRAMES - 1]).collect();
    assert_eq!(report.frames, frames.len());
    assert_eq!(report.files, 3 * frames.len());

    let pvd = std::fs::read_to_string(out.join("run.pvd")).unwrap();
    let doc = roxmltree::Document::parse(&pvd).unwrap();
    let sets: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("DataSet"))
        .collect();
    assert_eq!(sets.len(), 3 * frames.len());
    for s in &sets {
        assert!(out.join(s.attribute("file").unwrap()).exists());
    }
    let times: Vec<f64> = sets
        .iter()
        .map(|s| s.attribute("timestep").unwrap().parse().unwrap())
        .collect();
    assert_eq!(times[0], 0.0);
    assert_eq!(*times.last().unwrap(), time(FRAMES - 1));

    let n = particles();
    // Frame 20: keyframe; frame 29: three sparse updates after keyframe 28.
    for seq in [20u64, 29] {
        let p = read_vtp(&out.join(format!("particles_{seq:06}.vtp")));
        assert_eq!((p.points, p.verts, p.lines), (n, n, 0));
        assert_eq!(p.array("Verts/connectivity").len(), n);
        let f = p.array("capillary_force_n");
        assert_eq!(f.len(), 3 * n);
        for q in 0..n {
            let expected = force(q, seq);
            for c in 0..3 {
                assert_eq!(f[3 * q + c], expected[c], "frame {seq} particle {q}");
            }
        }
        let d = p.array("displacement_m");
        let snap = snapshot(seq - seq % SNAPSHOT_EVERY);
        let snap = if seq == FRAMES - 1 {
            snapshot(seq)
        } else {
            snap
        };
        for q in 0..n {
            assert_eq!(&d[3 * q..3 * q + 3], &snap.displacement_m[q][..]);
        }
        assert_eq!(p.array("TimeValue"), [time(seq)]);
        assert_eq!(p.array("snapshot_frame"), [snap.frame_seq as f64]);

        let b = read_vtp(&out.join(format!("bonds_{seq:06}.vtp")));
        assert_eq!((b.points, b.verts, b.lines), (n, 0, bonds()));
        assert_eq!(b.array("Lines/connectivity").len(), 2 * bonds());
        assert_eq!(b.array("Lines/offsets").len(), bonds());
        assert!(b.array("Verts/connectivity").is_empty());
        assert_eq!(b.array("normal_force_n"), &snap.normal_force_n[..]);
        let broken: f64 = b.array("broken").iter().sum();
        let expected = break_plan().iter().filter(|(s, _)| *s <= seq).count();
        assert_eq!(broken as usize, expected);
        // Kinds come from the break records: 1 normal, 2 shear.
        let kinds = b.array("kind");
        for x in breaks().iter().filter(|x| x.frame_seq <= seq) {
            let k = match x.kind {
                protocol::CrackKind::Normal => 1.0,
                protocol::CrackKind::Shear => 2.0,
            };
            assert_eq!(kinds[x.bond as usize], k);
        }
        // Bond lines join the particles the geometry rule names.
        let conn = b.array("Lines/connectivity");
        let (pp, _) = bond_particles(200);
        assert_eq!([conn[400], conn[401]], [pp[0] as f64, pp[1] as f64]);

        let g = throat_geometry();
        let t = read_vtp(&out.join(format!("throats_{seq:06}.vtp")));
        assert_eq!((t.points, t.lines), (2 * g.len(), g.len()));
        let sat = t.array("saturation");
        for (k, &s) in sat.iter().enumerate() {
            assert_eq!(s, f64::from(throat_saturation(&g, k, seq)));
        }
        assert_eq!(sat.len(), g.len());
    }
    // Frame 0 has its own snapshot.
    let p = read_vtp(&out.join("particles_000000.vtp"));
    assert_eq!(p.array("snapshot_frame"), [0.0]);
}

#[test]
fn a_consumer_output_merged_with_the_producer_recording_has_forces() {
    let dir = temp_dir("vtk-merge");
    let (prod, cons) = (dir.join("drying.mcap"), dir.join("run.mcap"));
    write(&prod, &producer_messages());
    write(&cons, &consumer_messages());
    // The consumer's output alone: no forces, no throats.
    let alone = Recording::open(&cons).unwrap();
    let r = export(&alone, &dir.join("alone"), 29).unwrap();
    assert_eq!(r.files, 2 * 2, "frames 0 and 29, particles and bonds only");
    let p = read_vtp(&dir.join("alone").join("particles_000029.vtp"));
    assert!(p.array("capillary_force_n").iter().all(|&v| v == 0.0));
    // Merged: forces and throats from the producer's file.
    let merged = Recording::open_all(&[cons.clone(), prod.clone()]).unwrap();
    let r = export(&merged, &dir.join("merged"), 29).unwrap();
    assert_eq!(r.files, 2 * 3);
    let p = read_vtp(&dir.join("merged").join("particles_000029.vtp"));
    let surface = SIZE[0] as usize - 1; // particle (4,0,0) is on two faces
    assert_eq!(
        p.array("capillary_force_n")[3 * surface],
        force(surface, 29)[0]
    );
    // A file of another run is refused, naming both.
    let mut other = producer_messages();
    if let protocol::Message::Header(h) = &mut other[0] {
        h.seed = 8;
    }
    let other_path = dir.join("other.mcap");
    write(&other_path, &other);
    let err = Recording::open_all(&[cons.clone(), other_path])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("other.mcap") && err.contains("run.mcap"),
        "{err}"
    );
}
