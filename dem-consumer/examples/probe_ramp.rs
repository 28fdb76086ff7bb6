#[path = "../tests/common/mod.rs"]
mod common;
use common::*;
fn main() {
    let dims = [3, 3, 4];
    let sets = ["bond.strength_over_force_scale=1e9", "contact.friction=0"];
    let load = |wet: f64| capillary_forces(dims, 1e-13, &|f| f64::from(face_hash(f) < wet));
    let mut d = dem(dims, GEL, &sets, 1e-13);
    for wet in [1.0, 0.5] {
        d.particles.external_force_n.copy_from_slice(&load(wet));
        d.external_forces_changed();
        let s: [f64;3] = d.particles.external_force_n.iter().fold([0.0;3], |a, f| dem_consumer::vec3::add(a, *f));
        println!("wet {wet} sum F {s:?}");
        for k in 0..3_000_000u64 {
            let sums = d.step();
            if k % 300_000 == 0 { println!("  {k} ratio {:.3e} ke {:.3e}", d.ratio(&sums), d.kinetic_energy_j()); }
        }
    }
}
