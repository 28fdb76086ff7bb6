use pnm_producer::{Scene, Simulation};
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let mut s = Scene::default();
    s.lattice.particles = [a[0].parse().unwrap(), a[1].parse().unwrap(), a[2].parse().unwrap()];
    s.liquid.regime = if a[3] == "immobile" { pnm_producer::scene::RegimeKind::Immobile } else { pnm_producer::scene::RegimeKind::Nonviscous };
    if a.len() > 4 { s.network.throat_radius_std_m = a[4].parse().unwrap(); }
    let mut sim = Simulation::new(&s).unwrap();
    let mut next = 1.0;
    while !sim.is_dry() {
        sim.step().unwrap();
        let sat = sim.saturation();
        if sat <= next {
            next -= 0.05;
            let wet = sim.phase.wet_surface_throats as f64 / sim.net.surface_throat_count() as f64;
            println!("S={sat:.3} t={:.4e} rate={:.3} wet={wet:.3} clusters={} period={:?}", sim.time_s(), sim.normalised_rate(), sim.cluster_count(), sim.period());
        }
    }
}
