//! The rigid-body modes: clusters of particles joined by any stiffness,
//! and the mass-weighted removal of each cluster's rigid part from a load
//! or a displacement (see the parent module, "Zero modes").

use super::*;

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
                    centroid: [0.0; 3],
                    j_inv: None,
                    with_theta: false,
                });
            }
            clusters[index[root]].particles.push(p as u32);
        }
        let i_rot = 0.4 * self.lattice.radius_m * self.lattice.radius_m;
        let lattice = &dem.lattice;
        clusters.retain(|c| !c.particles.iter().any(|&p| self.held_u[p as usize]));
        for c in &mut clusters {
            let m = c.particles.len() as f64;
            let mut x0 = [0.0; 3];
            for &p in &c.particles {
                x0 = add(x0, lattice.position_m(p as usize));
            }
            c.centroid = scale(x0, 1.0 / m);
            let theta_free = self.rotation && c.particles.iter().all(|&p| !self.held_t[p as usize]);
            let any_shear = c.particles.iter().any(|&p| sheared[p as usize]);
            // u = ω × x is a zero mode with θ = ω when rotations are free,
            // with θ = 0 only when nothing in the cluster resists shear.
            if !theta_free && any_shear {
                continue;
            }
            c.with_theta = theta_free;
            let mut j = [[0.0; 3]; 3];
            for &p in &c.particles {
                let x = sub(lattice.position_m(p as usize), c.centroid);
                let xx = dot(x, x);
                for (r, row) in j.iter_mut().enumerate() {
                    for (s, v) in row.iter_mut().enumerate() {
                        *v += if r == s { xx } else { 0.0 } - x[r] * x[s];
                    }
                }
            }
            if theta_free {
                for (r, row) in j.iter_mut().enumerate() {
                    row[r] += m * i_rot;
                }
            }
            let tr = j[0][0] + j[1][1] + j[2][2];
            if tr <= 0.0 {
                continue;
            }
            // A collinear cluster without θ has no mode about its axis:
            // the regularisation makes that component ~0 instead of singular.
            for (r, row) in j.iter_mut().enumerate() {
                row[r] += 1e-12 * tr;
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
        for c in &self.clusters {
            let m = c.particles.len() as f64;
            let mut mean = [0.0; 3];
            for &p in &c.particles {
                let p = p as usize;
                mean = add(mean, [r[6 * p], r[6 * p + 1], r[6 * p + 2]]);
            }
            mean = scale(mean, 1.0 / m);
            for &p in &c.particles {
                let p = p as usize;
                for x in 0..3 {
                    r[6 * p + x] -= mean[x];
                }
            }
            let Some(j_inv) = c.j_inv else { continue };
            // Moment (load) or angular momentum (displacement) about the centroid.
            let mut l = [0.0; 3];
            for &p in &c.particles {
                let pi = p as usize;
                let x = sub(lattice.position_m(pi), c.centroid);
                l = add(l, cross(x, [r[6 * pi], r[6 * pi + 1], r[6 * pi + 2]]));
                if c.with_theta {
                    let rot = if load {
                        // Generalised moment is stored / R.
                        scale([r[6 * pi + 3], r[6 * pi + 4], r[6 * pi + 5]], rr)
                    } else {
                        theta.as_ref().map_or([0.0; 3], |t| scale(t[pi], i_rot))
                    };
                    l = add(l, rot);
                }
            }
            let w = mat_vec(&j_inv, l);
            for &p in &c.particles {
                let pi = p as usize;
                let x = sub(lattice.position_m(pi), c.centroid);
                let v = cross(w, x);
                for k in 0..3 {
                    r[6 * pi + k] -= v[k];
                }
                if c.with_theta {
                    if load {
                        for k in 0..3 {
                            r[6 * pi + 3 + k] -= i_rot * w[k] / rr;
                        }
                    } else if let Some(t) = theta.as_mut() {
                        t[pi] = sub(t[pi], w);
                    }
                }
            }
        }
    }
}
