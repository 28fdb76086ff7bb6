//! The contact laws' nonlinear state: their linearisation for a Newton
//! step (overlapping or not, stick or slip), the Coulomb fixed point on
//! the slip limits, and the end-of-frame commit of the shear offsets.

use super::*;

impl<B: BondLaw> Solver<B> {
    /// Whether pair `(d, p)` is a contact under Coulomb friction (not held
    /// by a contact bond).
    fn frictional(&self, dem: &Dem, d: usize, p: usize) -> bool {
        self.mu > 0.0 && !(B::GRIPS_CONTACT && dem.bonds.dirs[d].intact[p])
    }

    /// Linearise the contact laws at the current state: a contact bears
    /// `K_n` while it overlaps (`closed`); a frictional contact whose
    /// elastic trial `−K_s (δ_s − s0)` lies outside its frozen limit slips,
    /// with tangent `K_s (lim/|trial|) (I − t̂ t̂ᵀ)`. True if any contact
    /// slips.
    pub(super) fn linearise(&mut self, dem: &Dem) -> bool {
        let mut any = false;
        for (d, p) in self.lattice.slots() {
            if B::GRIPS_CONTACT && dem.bonds.dirs[d].intact[p] {
                continue;
            }
            let frictional = self.frictional(dem, d, p);
            let f = self.pair_forces(dem, d, p);
            let pd = &mut self.pairs[d];
            // At the opening kink the tangent takes the closed side
            // within `kink_n` of it: the open side would make the
            // Newton step a mechanism (a particle held along the normal
            // by nothing else) that the line search then cuts to the
            // kink's distance, step after step.
            pd.closed[p] = f.overlap * self.kn >= -self.kink_n;
            let trial = scale(sub(f.delta_s, pd.s0[p]), -self.ks);
            let tn = norm(trial);
            let lim = pd.limit[p];
            let slips = frictional && (tn > lim || lim == 0.0);
            if slips {
                // No limit, no shear: the tangent is 0 (code without shear).
                pd.slip_c[p] = if lim > 0.0 { self.ks * lim / tn } else { 0.0 };
                pd.slip_dir[p] = if tn > 0.0 {
                    scale(trial, 1.0 / tn)
                } else {
                    [0.0; 3]
                };
            }
            pd.slip[p] = slips;
            any |= slips;
        }
        any
    }

    /// One step of the Coulomb fixed point over Tresca solves: every
    /// frictional contact's slip limit becomes `μ F_n` of the current
    /// (converged) solution, Anderson-accelerated, if any limit would move
    /// by more than `tol` \[N\]. Returns the largest move \[N\] (0 without
    /// friction).
    pub(super) fn update_limits(&mut self, dem: &Dem, tol: f64) -> f64 {
        if self.mu <= 0.0 {
            return 0.0;
        }
        let n = self.n;
        let mut lim_x = std::mem::take(&mut self.lim_x);
        let mut lim_g = std::mem::take(&mut self.lim_g);
        lim_x.clear();
        lim_x.resize(3 * n, 0.0);
        lim_g.clear();
        lim_g.resize(3 * n, 0.0);
        let mut change: f64 = 0.0;
        for (d, p) in self.lattice.slots() {
            if !self.frictional(dem, d, p) {
                continue;
            }
            let f = self.pair_forces(dem, d, p);
            let i = d * n + p;
            lim_x[i] = self.pairs[d].limit[p];
            lim_g[i] = self.mu * self.kn * f.overlap.max(0.0);
            change = change.max((lim_g[i] - lim_x[i]).abs());
        }
        let changed = change > tol;
        if changed {
            if lim_x.iter().all(|v| v.is_finite()) {
                self.anderson.mix(&lim_x, &mut lim_g);
            } else {
                // From the all-stick start (infinite limits): no history.
                self.anderson.reset();
            }
            for (d, p) in self.lattice.slots() {
                if self.frictional(dem, d, p) {
                    // Extrapolation may undershoot 0: a limit is a magnitude.
                    self.pairs[d].limit[p] = lim_g[d * n + p].max(0.0);
                }
            }
        }
        self.lim_x = lim_x;
        self.lim_g = lim_g;
        change
    }

    /// End of frame: turn slip and separation into shear offsets (so the
    /// next frame starts from this one's contact forces), and write the
    /// pair forces into the shared state for snapshots.
    pub(super) fn commit(&mut self, dem: &mut Dem) {
        for (d, p) in self.lattice.slots() {
            let f = self.pair_forces(dem, d, p);
            let cb_holds = B::GRIPS_CONTACT && dem.bonds.dirs[d].intact[p];
            let pd = &mut self.pairs[d];
            if !cb_holds {
                pd.closed[p] = f.overlap > 0.0;
                if !pd.closed[p] {
                    // The dynamic engine resets the shear of a separated contact.
                    pd.s0[p] = f.delta_s;
                } else if self.ks > 0.0 {
                    // The elastic law from here on gives the frame's
                    // shear force (moved by slip, unchanged by stick).
                    pd.s0[p] = add(f.delta_s, scale(f.contact_shear, 1.0 / self.ks));
                }
                pd.slip[p] = false;
            }
            let b = &mut dem.bonds.dirs[d];
            b.contact_shear_n[p] = f.contact_shear;
            b.bond_shear_n[p] = f.bond_shear;
            b.bond_moment_nm[p] = f.bond_moment;
            b.force_n[p] = f.force;
            b.moment_lower_nm[p] = f.moment_lower;
            b.moment_upper_nm[p] = f.moment_upper;
        }
        for v in dem.particles.velocity_m_s.iter_mut() {
            *v = [0.0; 3];
        }
        for w in dem.particles.angular_velocity_rad_s.iter_mut() {
            *w = [0.0; 3];
        }
    }
}
