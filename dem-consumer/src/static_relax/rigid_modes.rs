//! The rigid-body modes: clusters of particles joined by any stiffness,
//! and the mass-weighted removal of each cluster's rigid part from a load
//! or a displacement (see the parent module, "Zero modes").

use super::*;
use crate::lattice::orbital_inertia_m2;

impl<B: BondLaw> Solver<B> {
    /// Clusters of particles joined by any translational stiffness, with
    /// their rigid-body modes (see the module documentation).
    pub(super) fn build_clusters(&mut self, dem: &Dem) {
        let n = self.n;
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(parent: &mut [usize], mut x: usize) -> usize {
            while parent[x] != x {
                parent[x] = parent[parent[x]];
                x = parent[x];
            }
            x
        }
        let strides = self.lattice.strides;
        let mut sheared = vec![false; n];
        for (d, p) in self.lattice.slots() {
            let code = self.code(d, p, dem.bonds.dirs[d].intact[p]);
            let (a, b, _, _) = self.coefficients(code);
            if a > 0.0 || b > 0.0 {
                let q = p + strides[d];
                let (x, y) = (find(&mut parent, p), find(&mut parent, q));
                if x != y {
                    parent[x.max(y)] = x.min(y);
                }
                if b > 0.0 {
                    sheared[p] = true;
                    sheared[q] = true;
                }
            }
        }
        let mut index = vec![usize::MAX; n];
        let mut clusters: Vec<Cluster> = Vec::new();
        for p in 0..n {
            let root = find(&mut parent, p);
            if index[root] == usize::MAX {
                index[root] = clusters.len();
                clusters.push(Cluster {
                    particles: Vec::new(),
                    centroid: Vector3::zeros(),
                    j_inv: None,
                    with_theta: false,
                });
            }
            clusters[index[root]].particles.push(p as u32);
        }
        let i_rot = 0.4 * self.lattice.radius_m * self.lattice.radius_m;
        let lattice = &dem.lattice;
        clusters.retain(|c| !c.particles.iter().any(|&p| self.held_u[p as usize]));
        let position = |p: u32| Vector3::from(lattice.position_m(p as usize));
        for c in &mut clusters {
            let m = c.particles.len() as f64;
            c.centroid = lattice.centroid_m(c.particles.iter().map(|&p| p as usize));
            let theta_free = self.rotation && c.particles.iter().all(|&p| !self.held_t[p as usize]);
            let any_shear = c.particles.iter().any(|&p| sheared[p as usize]);
            // u = ω × x is a zero mode with θ = ω when rotations are free,
            // with θ = 0 only when nothing in the cluster resists shear.
            if !theta_free && any_shear {
                continue;
            }
            c.with_theta = theta_free;
            let mut j = orbital_inertia_m2(c.particles.iter().map(|&p| position(p) - c.centroid));
            if theta_free {
                for r in 0..3 {
                    j[(r, r)] += m * i_rot;
                }
            }
            let tr = j[(0, 0)] + j[(1, 1)] + j[(2, 2)];
            if tr <= 0.0 {
                continue;
            }
            // A collinear cluster without θ has no mode about its axis:
            // the regularisation makes that component ~0 instead of singular.
            for r in 0..3 {
                j[(r, r)] += 1e-12 * tr;
            }
            c.j_inv = solve3(&j);
        }
        self.clusters = clusters;
    }

    /// Remove the rigid-body part of a load (`load`) or of the displacement.
    pub(super) fn project(&self, dem: &Dem, r: &mut [f64], theta: Option<&mut [V3]>, load: bool) {
        let lattice = &dem.lattice;
        let rr = self.lattice.radius_m;
        let i_rot = 0.4 * rr * rr;
        let mut theta = theta;
        let v3 = |r: &[f64], i: usize| Vector3::new(r[i], r[i + 1], r[i + 2]);
        for c in &self.clusters {
            let m = c.particles.len() as f64;
            let mut mean = Vector3::zeros();
            for &p in &c.particles {
                mean += v3(r, 6 * p as usize);
            }
            mean *= 1.0 / m;
            for &p in &c.particles {
                let p = p as usize;
                for x in 0..3 {
                    r[6 * p + x] -= mean[x];
                }
            }
            let Some(j_inv) = c.j_inv else { continue };
            let arm = |p: usize| Vector3::from(lattice.position_m(p)) - c.centroid;
            // Moment (load) or angular momentum (displacement) about the centroid.
            let mut l = Vector3::zeros();
            for &p in &c.particles {
                let pi = p as usize;
                l += arm(pi).cross(&v3(r, 6 * pi));
                if c.with_theta {
                    l += if load {
                        // Generalised moment is stored / R.
                        v3(r, 6 * pi + 3) * rr
                    } else {
                        theta
                            .as_ref()
                            .map_or(Vector3::zeros(), |t| Vector3::from(t[pi]) * i_rot)
                    };
                }
            }
            let w = j_inv * l;
            for &p in &c.particles {
                let pi = p as usize;
                let v = w.cross(&arm(pi));
                for k in 0..3 {
                    r[6 * pi + k] -= v[k];
                }
                if c.with_theta {
                    if load {
                        for k in 0..3 {
                            r[6 * pi + 3 + k] -= i_rot * w[k] / rr;
                        }
                    } else if let Some(t) = theta.as_mut() {
                        t[pi] = (Vector3::from(t[pi]) - w).into();
                    }
                }
            }
        }
    }
}
