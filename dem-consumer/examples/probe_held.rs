// Probe: hold the saturated load and watch the rigid-body content of the motion.
#[path = "../tests/common/mod.rs"]
mod common;
use common::*;
use dem_consumer::vec3::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let f: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(7e-8);
    let steps: u64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(300_000);
    let extra: Vec<&str> = args[3.min(args.len())..].iter().map(|s| s.as_str()).collect();
    let dims: [usize; 3] = std::env::var("DIMS").map(|s| { let v: Vec<usize> = s.split(",").map(|x| x.parse().unwrap()).collect(); [v[0], v[1], v[2]] }).unwrap_or([5, 5, 10]);
    let mut ov = vec!["bond.strength_pa=1e30"];
    ov.extend(extra);
    let mut dem = dem(dims, ALUMINA, &ov, f);
    let forces = capillary_forces(dims, f, &|_| 1.0);
    dem.particles.external_force_n.copy_from_slice(&forces);
    dem.external_forces_changed();
    let n = dem.lattice.particle_count;
    let m = dem.mass_kg;
    let inertia = dem.inertia_kg_m2;
    // centroid
    let mut c = [0.0; 3];
    for p in 0..n { c = add(c, dem.lattice.position_m(p)); }
    c = scale(c, 1.0 / n as f64);
    println!("dt {:e}", dem.time_step_s());
    for s in 0..=steps {
        let sums = dem.step();
        if s % 10_000 == 0 {
            // angular momentum about centroid, linear momentum
            let mut lmom = [0.0; 3];
            let mut ang = [0.0; 3];
            let mut spin = [0.0; 3];
            let mut torque = [0.0; 3];
            for p in 0..n {
                let x = sub(dem.position_m(p), c);
                let v = dem.particles.velocity_m_s[p];
                lmom = add(lmom, scale(v, m));
                ang = add(ang, scale(cross(x, v), m));
                spin = add(spin, scale(dem.particles.angular_velocity_rad_s[p], inertia));
                torque = add(torque, cross(x, dem.particles.external_force_n[p]));
            }
            let ke = dem.kinetic_energy_j();
            println!(
                "{s:>8} ratio {:.2e} KE {:.2e} maxu {:.2e} |P| {:.2e} |L_orb| {:.2e} |L_spin| {:.2e} L_tot {:?} torque {:.2e}",
                dem.ratio(&sums), ke, dem.max_displacement_m(), norm(lmom), norm(ang), norm(spin),
                add(ang, spin).map(|x| format!("{x:.2e}")), norm(torque)
            );
        }
    }
}
