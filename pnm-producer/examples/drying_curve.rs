//! Prints a drying curve (every 5 % of saturation) by stepping the
//! simulation directly:
//! `cargo run --release -p pnm-producer --example drying_curve -- 10 10 20 immobile [std_m]`

use pnm_producer::scene::RegimeKind;
use pnm_producer::{Scene, Simulation};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let mut s = Scene::default();
    if a.len() >= 3 {
        s.lattice.particles = [0, 1, 2].map(|i| a[i].parse().expect("Px Py Pz"));
    }
    if a.get(3).map(String::as_str) == Some("immobile") {
        s.liquid.regime = RegimeKind::Immobile;
    }
    if let Some(std) = a.get(4) {
        s.network.throat_radius_std_m = std.parse().expect("std [m]");
    }
    let mut sim = Simulation::new(&s).expect("scene");
    println!("saturation time_s normalised_rate surface_wet clusters period");
    let mut next = 1.0;
    while !sim.is_dry() {
        sim.step().expect("step");
        let sat = sim.saturation();
        if sat <= next || sim.is_dry() {
            next = sat - 0.05;
            let wet = sim.phase.wet_surface_throats as f64 / sim.net.surface_throat_count() as f64;
            println!(
                "{sat:.3} {:.4e} {:.3} {wet:.3} {} {:?}",
                sim.time_s(),
                sim.normalised_rate(),
                sim.cluster_count(),
                sim.period()
            );
        }
    }
}
