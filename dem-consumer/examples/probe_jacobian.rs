// Probe: finite-difference Jacobian of the kernel's forces and moments at a loaded equilibrium.
#[path = "../tests/common/mod.rs"]
mod common;
use common::*;
use dem_consumer::Dem;
use dem_consumer::vec3::*;
use nalgebra::DMatrix;

fn net(dem: &Dem) -> Vec<f64> {
    let n = dem.lattice.particle_count;
    let mut g = vec![0.0; 6 * n];
    for p in 0..n {
        for a in 0..3 {
            g[6 * p + a] += dem.particles.external_force_n[p][a];
        }
    }
    for (d, p) in dem.lattice.slots() {
        let q = p + dem.lattice.strides[d];
        let b = &dem.bonds.dirs[d];
        for a in 0..3 {
            g[6 * q + a] += b.force_n[p][a];
            g[6 * p + a] -= b.force_n[p][a];
            g[6 * p + 3 + a] += b.moment_lower_nm[p][a];
            g[6 * q + 3 + a] += b.moment_upper_nm[p][a];
        }
    }
    g
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let f: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(7e-8);
    let dims = [args.get(2).map(|s| s.parse().unwrap()).unwrap_or(5), 5, 10];
    let extra: Vec<&str> = args[3.min(args.len())..].iter().map(|s| s.as_str()).collect();
    let mut ov = vec!["bond.strength_pa=1e30"];
    ov.extend(extra);
    let mut dem = dem(dims, ALUMINA, &ov, f);
    let forces = capillary_forces(dims, f, &|_| 1.0);
    dem.particles.external_force_n.copy_from_slice(&forces);
    dem.external_forces_changed();
    let mut last = 1.0;
    for _ in 0..60_000 {
        let s = dem.step();
        last = dem.ratio(&s);
    }
    println!("equilibrium ratio {last:.2e}, max u {:.2e}", dem.max_displacement_m());
    let n = dem.lattice.particle_count;
    let dt = dem.time_step_s();
    dem.effect_set.viscous = false;
    let base_p = dem.particles.clone();
    let base_b = dem.bonds.clone();
    let r = dem.lattice.radius_m;
    let eps_u = 1e-14;
    let mut k = DMatrix::<f64>::zeros(6 * n, 6 * n);
    let eval = |dem: &mut Dem, j: usize, e: f64| -> Vec<f64> {
        dem.particles = base_p.clone();
        dem.bonds = base_b.clone();
        for p in 0..n {
            dem.particles.velocity_m_s[p] = [0.0; 3];
            dem.particles.angular_velocity_rad_s[p] = [0.0; 3];
        }
        let (p, a) = (j / 6, j % 6);
        if a < 3 {
            dem.particles.displacement_m[p][a] += e;
            dem.particles.velocity_m_s[p][a] = e / dt;
        } else {
            dem.particles.angular_velocity_rad_s[p][a - 3] = e / dt;
        }
        dem.step();
        net(dem)
    };
    for j in 0..6 * n {
        let e = if j % 6 < 3 { eps_u } else { eps_u / r };
        let gp = eval(&mut dem, j, e);
        let gm = eval(&mut dem, j, -e);
        for i in 0..6 * n {
            k[(i, j)] = -(gp[i] - gm[i]) / (2.0 * e);
        }
    }
    // Mass-normalise.
    let m = dem.mass_kg;
    let inertia = dem.inertia_kg_m2;
    let s: Vec<f64> = (0..6 * n)
        .map(|i| if i % 6 < 3 { 1.0 / m.sqrt() } else { 1.0 / inertia.sqrt() })
        .collect();
    let mut kn = k.clone();
    for i in 0..6 * n {
        for j in 0..6 * n {
            kn[(i, j)] *= s[i] * s[j];
        }
    }
    let sym = (&kn + kn.transpose()) * 0.5;
    let anti = (&kn - kn.transpose()) * 0.5;
    println!(
        "|sym|_F {:.3e}  |anti|_F {:.3e}  ratio {:.3e}  max|anti| {:.3e} max|sym| {:.3e}",
        sym.norm(),
        anti.norm(),
        anti.norm() / sym.norm(),
        anti.amax(),
        sym.amax()
    );
    let eig = sym.clone().symmetric_eigen();
    let mut idx: Vec<usize> = (0..6 * n).collect();
    idx.sort_by(|&a, &b| eig.eigenvalues[a].partial_cmp(&eig.eigenvalues[b]).unwrap());
    // Rigid modes (mass-normalised coordinates): translations and rotations about the centroid.
    let mut c = [0.0; 3];
    for p in 0..n {
        c = add(c, dem.lattice.position_m(p));
    }
    c = scale(c, 1.0 / n as f64);
    let mut rigid = Vec::new();
    for a in 0..6 {
        let mut v = nalgebra::DVector::<f64>::zeros(6 * n);
        for p in 0..n {
            let x = sub(dem.lattice.position_m(p), c);
            let mut e = [0.0; 3];
            e[a % 3] = 1.0;
            if a < 3 {
                for b in 0..3 {
                    v[6 * p + b] = e[b] / s[6 * p + b];
                }
            } else {
                let t = cross(e, x);
                for b in 0..3 {
                    v[6 * p + b] = t[b] / s[6 * p + b];
                    v[6 * p + 3 + b] = e[b] / s[6 * p + 3 + b];
                }
            }
        }
        rigid.push(v.normalize());
    }
    println!("lowest eigenvalues of the symmetric part (1/s^2) and their rigid-mode content [tx ty tz rx ry rz]:");
    for &i in idx.iter().take(9) {
        let v = eig.eigenvectors.column(i);
        let proj: Vec<String> = rigid.iter().map(|r| format!("{:.3}", r.dot(&v).abs())).collect();
        println!("  {:+.4e}  -> rate {:.3e} 1/s   {:?}", eig.eigenvalues[i], (-eig.eigenvalues[i]).max(0.0).sqrt(), proj);
    }
    println!("highest: {:.4e}", eig.eigenvalues[idx[6 * n - 1]]);
    // Rayleigh quotient of the analytic dead-load rotation stiffness.
    for a in 3..6 {
        let v = &rigid[a];
        println!("rigid rotation {}: v^T K v = {:+.4e}, v^T A-part = {:.3e}", a - 3, v.dot(&(&kn * v)), v.dot(&(&anti * v)));
    }
    let mut kz = 0.0;
    let mut iz = 0.0;
    for p in 0..n {
        let x = sub(dem.lattice.position_m(p), c);
        let fe = dem.particles.external_force_n[p];
        kz += -(x[0] * fe[0] + x[1] * fe[1]);
        iz += m * (x[0] * x[0] + x[1] * x[1]) + inertia;
    }
    println!("dead-load rotation about z: k = -sum(x F_x + y F_y) = {kz:.4e} N m, I_z = {iz:.4e}, predicted rate sqrt(k/I) = {:.4e} 1/s (=> {:.3e} per step)", (kz / iz).sqrt(), (kz / iz).sqrt() * dt);
}
