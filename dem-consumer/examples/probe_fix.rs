// Probe two remedies for the held-load growth: hold the rigid-body motion, or let the loads follow the body.
#[path = "../tests/common/mod.rs"]
mod common;
use common::*;
use dem_consumer::vec3::*;
use nalgebra::{Matrix3, Rotation3, Vector3};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args[1].clone();
    let f: f64 = args[2].parse().unwrap();
    let steps: u64 = args[3].parse().unwrap();
    let extra: Vec<&str> = args[4..].iter().map(|s| s.as_str()).collect();
    let dims = [5, 5, 10];
    let mut ov = vec!["bond.strength_pa=1e30"];
    ov.extend(extra);
    let mut dem = dem(dims, ALUMINA, &ov, f);
    let f0 = capillary_forces(dims, f, &|_| 1.0);
    dem.particles.external_force_n.copy_from_slice(&f0);
    dem.external_forces_changed();
    let n = dem.lattice.particle_count;
    let (m, ip) = (dem.mass_kg, dem.inertia_kg_m2);
    let dt = dem.time_step_s();
    let mut q = Rotation3::<f64>::identity();
    let mut u_ref: Option<Vec<V3>> = None;
    let t0 = std::time::Instant::now();
    for s in 1..=steps {
        let sums = dem.step();
        if mode != "none" {
            // Rigid-body velocity (V, Ω) of the aggregate about its centroid.
            let mut c = [0.0; 3];
            for p in 0..n { c = add(c, dem.position_m(p)); }
            c = scale(c, 1.0 / n as f64);
            let mut pm = [0.0; 3];
            let mut l = Vector3::zeros();
            let mut it = Matrix3::<f64>::identity() * (ip * n as f64);
            for p in 0..n {
                let x = sub(dem.position_m(p), c);
                let v = dem.particles.velocity_m_s[p];
                pm = add(pm, scale(v, m));
                let xv = Vector3::from(x);
                l += Vector3::from(cross(x, v)) * m + Vector3::from(dem.particles.angular_velocity_rad_s[p]) * ip;
                it += (Matrix3::identity() * xv.norm_squared() - xv * xv.transpose()) * m;
            }
            let omega = it.try_inverse().unwrap() * l;
            let vel = scale(pm, 1.0 / (m * n as f64));
            if mode == "hold" {
                let w: V3 = omega.into();
                for p in 0..n {
                    let x = sub(dem.position_m(p), c);
                    let vp = &mut dem.particles.velocity_m_s[p];
                    *vp = sub(sub(*vp, vel), cross(w, x));
                    let wp = &mut dem.particles.angular_velocity_rad_s[p];
                    *wp = sub(*wp, w);
                }
            } else {
                q = Rotation3::new(omega * dt) * q;
                for p in 0..n {
                    dem.particles.external_force_n[p] = (q * Vector3::from(f0[p])).into();
                }
            }
        }
        if s == 60_000 { u_ref = Some(dem.particles.displacement_m.clone()); }
        if s % 100_000 == 0 || s == steps {
            let dev = u_ref.as_ref().map(|r| max_rel_diff(&dem.particles.displacement_m, r)).unwrap_or(f64::NAN);
            println!("{mode} {s:>8} ratio {:.2e} KE {:.2e} maxu {:.3e} dev-from-60k {:.2e} angle {:.2e}  ({:.1} s)",
                dem.ratio(&sums), dem.kinetic_energy_j(), dem.max_displacement_m(), dev, q.angle(), t0.elapsed().as_secs_f64());
        }
    }
}
