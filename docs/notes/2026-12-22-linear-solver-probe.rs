//! Probe (issue 22, candidate 3): PCG on the frictionless opening solve
//! with block Jacobi and with a two-level aggregation preconditioner
//! (2×2×2 particles per aggregate, its six rigid modes as coarse space,
//! Galerkin coarse matrix factorised by faer), against the shipped direct
//! factor. Throwaway code: `cargo test --release -p dem-consumer --lib
//! probe_mg -- --ignored --nocapture` with `PROBE_DIMS=40x40x80`.

use super::*;
use crate::law::parallel_bond::ParallelBond;
use crate::material::MaterialSource;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use nalgebra::{Matrix6, Vector6};
use std::collections::HashMap;
use std::time::Instant;

fn dims() -> [usize; 3] {
    let s = std::env::var("PROBE_DIMS").unwrap_or("10x10x20".into());
    let v: Vec<usize> = s.split('x').map(|x| x.parse().unwrap()).collect();
    [v[0], v[1], v[2]]
}

/// y = K x from the lower-triangle CSC.
fn matvec(col_ptr: &[usize], row_idx: &[usize], values: &[f64], x: &[f64], y: &mut [f64]) {
    y.fill(0.0);
    for j in 0..x.len() {
        let xj = x[j];
        let mut acc = 0.0;
        for at in col_ptr[j]..col_ptr[j + 1] {
            let i = row_idx[at];
            let v = values[at];
            if i == j {
                acc += v * xj;
            } else {
                y[i] += v * xj;
                acc += v * x[i];
            }
        }
        y[j] += acc;
    }
}

fn block(
    col_ptr: &[usize],
    row_idx: &[usize],
    values: &[f64],
    rp: usize,
    cp: usize,
) -> Matrix6<f64> {
    // Block (row particle rp ≥ col particle cp) of the lower triangle.
    let mut m = Matrix6::zeros();
    for a in 0..6 {
        let col = 6 * cp + a;
        for at in col_ptr[col]..col_ptr[col + 1] {
            let i = row_idx[at];
            if i / 6 == rp {
                m[(i % 6, a)] = values[at];
                if rp == cp {
                    m[(a, i % 6)] = values[at];
                }
            }
        }
    }
    m
}

struct TwoLevel {
    dinv: Vec<Matrix6<f64>>,
    /// Aggregate of each particle and the particle's P block.
    agg: Vec<usize>,
    pblk: Vec<Matrix6<f64>>,
    nc: usize,
    coarse: faer::sparse::linalg::solvers::Llt<usize, f64>,
    omega: f64,
    nu: usize,
}

fn probe_dem(d: [usize; 3]) -> Dem {
    let r = 250e-9;
    let src = MaterialSource::parse(
        "test",
        "test",
        include_str!("../../../materials/stiff-alumina.toml"),
    )
    .unwrap();
    let m = src.resolve(r, 1e-8).unwrap();
    let mut dem = Dem::new(Lattice::new(d, r).unwrap(), m, 1).unwrap();
    // Capillary-like compression: every surface particle pushed inward
    // across each face it lies on, 1e-8 N, plus a top pull gradient.
    let l = dem.lattice.clone();
    for p in 0..l.particle_count {
        let c = l.coords(p);
        let mut f = [0.0; 3];
        for ax in 0..3 {
            if c[ax] == 0 {
                f[ax] += 1e-8;
            }
            if c[ax] + 1 == d[ax] {
                f[ax] -= 1e-8 * (1.0 + 0.3 * (c[(ax + 1) % 3] as f64 / d[(ax + 1) % 3] as f64));
            }
        }
        dem.particles.external_force_n[p] = f;
    }
    dem.external_forces_changed();
    dem
}

#[test]
#[ignore]
fn probe_mg() {
    let d = dims();
    let mut dem = probe_dem(d);
    let bond = *ParallelBond::of(&dem.params.bond).unwrap();
    let t = Instant::now();
    let mut s = Solver::new(&dem, bond, &StaticSettings::default()).unwrap();
    let t_new = t.elapsed().as_secs_f64();
    s.codes = s.signature(&dem);
    s.build_clusters(&dem);
    let t = Instant::now();
    s.assemble(&dem);
    let t_asm = t.elapsed().as_secs_f64();
    let ndof = 6 * s.n;
    let mut b = vec![0.0; ndof];
    let bn = s.true_residual(&dem, &mut b);
    let tol = 1e-10 * bn;
    let col_ptr: Vec<usize> = s.col_ptr.to_vec();
    let row_idx: Vec<usize> = {
        let l = &s.lattice;
        let mut row_idx = Vec::new();
        for p in 0..s.n {
            let ups: Vec<usize> = (0..3)
                .filter(|&d| l.slot_has_bond(d, p))
                .map(|d| p + l.strides[d])
                .collect();
            for a in 0..6 {
                for b in a..6 {
                    row_idx.push(6 * p + b);
                }
                for &q in &ups {
                    for b in 0..6 {
                        row_idx.push(6 * q + b);
                    }
                }
            }
        }
        row_idx
    };
    let values = s.values.clone();
    println!(
        "PROBE dims {d:?} ndof {ndof} nnz(lower) {} new {t_new:.2}s assemble {t_asm:.2}s |b| {bn:.3e} load avg {}",
        values.len(),
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    let apply = |x: &[f64], y: &mut [f64]| matvec(&col_ptr, &row_idx, &values, x, y);
    let mut w = vec![0.0; ndof];
    let t = Instant::now();
    for _ in 0..10 {
        apply(&b, &mut w);
    }
    let t_mv = t.elapsed().as_secs_f64() / 10.0;
    println!("PROBE matvec {:.2} ms", 1e3 * t_mv);

    // Block Jacobi.
    let n = s.n;
    let dinv: Vec<Matrix6<f64>> = (0..n)
        .map(|p| {
            block(&col_ptr, &row_idx, &values, p, p)
                .try_inverse()
                .unwrap()
        })
        .collect();
    let bj = |r: &[f64], z: &mut [f64]| {
        for p in 0..n {
            let v = dinv[p] * Vector6::from_column_slice(&r[6 * p..6 * p + 6]);
            z[6 * p..6 * p + 6].copy_from_slice(v.as_slice());
        }
    };
    let run = |name: &str, setup: f64, pre: &mut dyn FnMut(&[f64], &mut [f64]), cap: u64| {
        let mut x = vec![0.0; ndof];
        let mut r = b.clone();
        let mut work = pcg::Work::default();
        let t = Instant::now();
        let out = pcg::solve(
            &mut x,
            &mut r,
            tol,
            cap,
            &mut work,
            |v, o| apply(v, o),
            |v, o| pre(v, o),
        );
        let el = t.elapsed().as_secs_f64();
        // True residual of the assembled operator.
        let mut kx = vec![0.0; ndof];
        apply(&x, &mut kx);
        let tr: f64 = kx
            .iter()
            .zip(&b)
            .map(|(a, c)| (a - c) * (a - c))
            .sum::<f64>()
            .sqrt()
            / bn;
        println!(
            "PROBE {name}: setup {setup:.2}s, {} its, {:.2}s ({:.2} ms/it), rel residual {tr:.2e}, converged {}",
            out.iterations,
            el,
            1e3 * el / out.iterations.max(1) as f64,
            out.converged
        );
        x
    };
    let cap = 20_000;
    let x0 = run("block Jacobi", 0.0, &mut |r, z| bj(r, z), cap);
    {
        // One bond broken (a z-bond at the centre of the top layer pair,
        // then one in the middle of the body): warm-started re-solve.
        for (label, c) in [
            ("top", [d[0] / 2, d[1] / 2, d[2] - 2]),
            ("middle", [d[0] / 2, d[1] / 2, d[2] / 2]),
        ] {
            let p = s.lattice.index(c);
            dem.bonds.dirs[2].intact[p] = false;
            s.codes = s.signature(&dem);
            s.assemble(&dem);
            let v2 = s.values.clone();
            let apply2 = |x: &[f64], y: &mut [f64]| matvec(&col_ptr, &row_idx, &v2, x, y);
            let dinv2: Vec<Matrix6<f64>> = (0..n)
                .map(|p| block(&col_ptr, &row_idx, &v2, p, p).try_inverse().unwrap())
                .collect();
            let mut x = x0.clone();
            let mut r = vec![0.0; ndof];
            apply2(&x, &mut r);
            for i in 0..ndof {
                r[i] = b[i] - r[i];
            }
            let r0 = r.iter().map(|v| v * v).sum::<f64>().sqrt() / bn;
            let mut work = pcg::Work::default();
            let t = Instant::now();
            let out = pcg::solve(
                &mut x,
                &mut r,
                tol,
                cap,
                &mut work,
                |v, o| apply2(v, o),
                |r, z| {
                    for p in 0..n {
                        let v = dinv2[p] * Vector6::from_column_slice(&r[6 * p..6 * p + 6]);
                        z[6 * p..6 * p + 6].copy_from_slice(v.as_slice());
                    }
                },
            );
            let el = t.elapsed().as_secs_f64();
            let dx = x
                .iter()
                .zip(&x0)
                .map(|(a, c)| (a - c) * (a - c))
                .sum::<f64>()
                .sqrt()
                / x0.iter().map(|a| a * a).sum::<f64>().sqrt();
            println!(
                "PROBE one {label} bond broken, warm start: start residual {r0:.2e}, {} its, {el:.2}s, |Δx|/|x| {dx:.2e}, converged {}",
                out.iterations, out.converged
            );
            dem.bonds.dirs[2].intact[p] = true;
        }
        s.codes = s.signature(&dem);
        s.assemble(&dem);
    }

    // Two-level aggregation.
    let t = Instant::now();
    let ad = [d[0].div_ceil(2), d[1].div_ceil(2), d[2].div_ceil(2)];
    let nc = ad[0] * ad[1] * ad[2];
    let radius = s.lattice.radius_m;
    let mut agg = vec![0; n];
    let mut pblk = vec![Matrix6::zeros(); n];
    let mut centre = vec![[0.0f64; 3]; nc];
    let mut count = vec![0usize; nc];
    for p in 0..n {
        let c = s.lattice.coords(p);
        let a = (c[2] / 2 * ad[1] + c[1] / 2) * ad[0] + c[0] / 2;
        agg[p] = a;
        let x = s.lattice.position_m(p);
        for k in 0..3 {
            centre[a][k] += x[k];
        }
        count[a] += 1;
    }
    for a in 0..nc {
        for k in 0..3 {
            centre[a][k] /= count[a] as f64;
        }
    }
    for p in 0..n {
        let x = s.lattice.position_m(p);
        let y: [f64; 3] = std::array::from_fn(|k| (x[k] - centre[agg[p]][k]) / radius);
        let mut m = Matrix6::identity();
        // u = t − [y]× (Rθ)   (y in units of R)
        let yx = Matrix3::new(0.0, -y[2], y[1], y[2], 0.0, -y[0], -y[1], y[0], 0.0);
        for i in 0..3 {
            for j in 0..3 {
                m[(i, 3 + j)] = -yx[(i, j)];
            }
        }
        pblk[p] = m;
    }
    let mut kc: HashMap<(usize, usize), Matrix6<f64>> = HashMap::new();
    let mut add = |a: usize, bb: usize, m: Matrix6<f64>| {
        *kc.entry((a, bb)).or_insert_with(Matrix6::zeros) += m;
    };
    let strides = s.lattice.strides;
    for p in 0..n {
        let kpp = block(&col_ptr, &row_idx, &values, p, p);
        add(agg[p], agg[p], pblk[p].transpose() * kpp * pblk[p]);
        for dd in 0..3 {
            if !s.lattice.slot_has_bond(dd, p) {
                continue;
            }
            let q = p + strides[dd];
            let kqp = block(&col_ptr, &row_idx, &values, q, p);
            let m = pblk[q].transpose() * kqp * pblk[p];
            add(agg[q], agg[p], m);
            add(agg[p], agg[q], m.transpose());
        }
    }
    let mut trip = Vec::new();
    for (&(a, bb), m) in &kc {
        for i in 0..6 {
            for j in 0..6 {
                if m[(i, j)] != 0.0 {
                    trip.push(Triplet::new(6 * a + i, 6 * bb + j, m[(i, j)]));
                }
            }
        }
    }
    let kcm = SparseColMat::<usize, f64>::try_new_from_triplets(6 * nc, 6 * nc, &trip).unwrap();
    let coarse = kcm.sp_cholesky(Side::Lower).expect("coarse factor");
    let t_setup = t.elapsed().as_secs_f64();
    println!(
        "PROBE coarse: {} dofs, {} nnz, setup {t_setup:.2}s",
        6 * nc,
        trip.len()
    );
    let variants: &[(f64, usize)] = if n > 100_000 {
        &[]
    } else {
        &[(0.5, 1), (0.5, 2), (0.7, 2), (0.5, 4)]
    };
    for &(omega, nu) in variants {
        let tl = TwoLevel {
            dinv: dinv.clone(),
            agg: agg.clone(),
            pblk: pblk.clone(),
            nc,
            coarse: coarse.clone(),
            omega,
            nu,
        };
        let mut res = vec![0.0; ndof];
        let mut kz = vec![0.0; ndof];
        let mut pre = |r: &[f64], z: &mut [f64]| {
            z.fill(0.0);
            let smooth = |z: &mut [f64], res: &mut [f64], kz: &mut [f64]| {
                apply(z, kz);
                for i in 0..ndof {
                    res[i] = r[i] - kz[i];
                }
                for p in 0..n {
                    let v = tl.dinv[p] * Vector6::from_column_slice(&res[6 * p..6 * p + 6]);
                    for k in 0..6 {
                        z[6 * p + k] += tl.omega * v[k];
                    }
                }
            };
            for _ in 0..tl.nu {
                smooth(z, &mut res, &mut kz);
            }
            apply(z, &mut kz);
            let mut rc = Mat::<f64>::zeros(6 * tl.nc, 1);
            for p in 0..n {
                let rv = Vector6::from_fn(|i, _| r[6 * p + i] - kz[6 * p + i]);
                let c = tl.pblk[p].transpose() * rv;
                for k in 0..6 {
                    rc[(6 * tl.agg[p] + k, 0)] += c[k];
                }
            }
            let zc = faer::linalg::solvers::Solve::solve(&tl.coarse, &rc);
            for p in 0..n {
                let c = Vector6::from_fn(|i, _| zc[(6 * tl.agg[p] + i, 0)]);
                let v = tl.pblk[p] * c;
                for k in 0..6 {
                    z[6 * p + k] += v[k];
                }
            }
            for _ in 0..tl.nu {
                smooth(z, &mut res, &mut kz);
            }
        };
        run(
            &format!("two-level ω {omega} ν {nu}"),
            t_setup,
            &mut pre,
            5_000,
        );
    }

    // The shipped direct factor, where it fits.
    if let Some(f) = s.factor.as_mut() {
        let t = Instant::now();
        f.factorise(&s.values, &StopRequest::NEVER).unwrap();
        let t_f = t.elapsed().as_secs_f64();
        let mut x = b.clone();
        let t = Instant::now();
        f.solve_in_place(&mut x);
        let t_s = t.elapsed().as_secs_f64();
        let mut kx = vec![0.0; ndof];
        apply(&x, &mut kx);
        let tr: f64 = kx
            .iter()
            .zip(&b)
            .map(|(a, c)| (a - c) * (a - c))
            .sum::<f64>()
            .sqrt()
            / bn;
        println!(
            "PROBE direct factor: factorise {t_f:.2}s, solve {t_s:.3}s, rel residual {tr:.2e}, L entries {}",
            f.len()
        );
    }
}
