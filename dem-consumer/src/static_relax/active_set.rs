//! The contact active set: open/closed and stick/slip states updated from
//! the current solution (with the chatter guard), a hash of the state for
//! cycle detection, and the end-of-frame commit of the shear offsets.

use super::*;

impl Solver {
    /// Update contact states from the current solution; true if anything
    /// changed (a state, or a slip force by more than `tol` [N]). Only the
    /// violations within a factor [`FLIP_FRACTION`] of the largest one
    /// (measured as a force) flip in one iteration: flipping all at once
    /// makes contacts at overlaps ~10⁻¹³ m chatter, since closing one adds a
    /// spring K_n ≫ k̄_n A that pushes its neighbours open.
    pub(super) fn update_active_set(
        &mut self,
        dem: &Dem,
        tol: f64,
        fraction: f64,
    ) -> (bool, usize) {
        // (violation [N], d, p, kind): 0 open, 1 close, 2 stick→slip, 3 slip→stick.
        let mut flips: Vec<(f64, usize, usize, u8)> = Vec::new();
        let mut changed = false;
        for d in 0..3 {
            for p in 0..self.n {
                if !self.slot_exists(d, p) {
                    continue;
                }
                let intact = dem.bonds.dirs[d].intact[p];
                if self.cb.is_some() && intact {
                    continue;
                }
                let f = self.pair_forces(dem, d, p);
                let pd = &mut self.pairs[d];
                if pd.closed[p] && f.overlap < 0.0 {
                    flips.push((-f.overlap * self.kn, d, p, 0));
                    continue;
                }
                if !pd.closed[p] {
                    if f.overlap > 0.0 {
                        flips.push((f.overlap * self.kn, d, p, 1));
                    }
                    continue;
                }
                if self.mu <= 0.0 {
                    continue;
                }
                // Elastic predictor from the frame's committed offset; if it
                // leaves the Coulomb cone, return radially onto it.
                let limit = self.mu * self.kn * f.overlap.max(0.0);
                let trial = scale(sub(f.delta_s, pd.s0[p]), -self.ks);
                let tn = norm(trial);
                if tn > limit * (1.0 + 1e-12) {
                    let force = scale(trial, limit / tn);
                    if pd.slip[p] {
                        if norm(sub(force, pd.slip_force[p])) > tol {
                            changed = true;
                        }
                        pd.slip_force[p] = force;
                        pd.s_iter[p] = add(f.delta_s, scale(force, 1.0 / self.ks));
                    } else {
                        flips.push((tn - limit, d, p, 2));
                    }
                } else if pd.slip[p] {
                    flips.push((limit - tn, d, p, 3));
                }
            }
        }
        // Hysteresis: a contact that already flipped MAX_FLIPS times since
        // the last break keeps its state (chatter); counted, not hidden.
        let before = flips.len();
        flips.retain(|&(_, d, p, _)| self.pairs[d].flips[p] < MAX_FLIPS);
        self.frozen_violations = before - flips.len();
        let vmax = flips.iter().map(|f| f.0).fold(0.0, f64::max);
        let mut flipped = 0;
        for &(v, d, p, kind) in &flips {
            if v < fraction * vmax || (fraction >= 1.0 && flipped > 0) {
                continue;
            }
            changed = true;
            flipped += 1;
            let f = self.pair_forces(dem, d, p);
            let pd = &mut self.pairs[d];
            pd.flips[p] += 1;
            match kind {
                0 => {
                    pd.closed[p] = false;
                    pd.slip[p] = false;
                }
                1 => {
                    pd.closed[p] = true;
                    pd.slip[p] = false;
                    pd.s_iter[p] = pd.s0[p];
                }
                2 => {
                    let limit = self.mu * self.kn * f.overlap.max(0.0);
                    let trial = scale(sub(f.delta_s, pd.s0[p]), -self.ks);
                    let tn = norm(trial);
                    let force = if tn > 0.0 {
                        scale(trial, limit / tn)
                    } else {
                        [0.0; 3]
                    };
                    pd.slip[p] = true;
                    pd.slip_force[p] = force;
                    pd.s_iter[p] = add(f.delta_s, scale(force, 1.0 / self.ks));
                }
                _ => {
                    pd.slip[p] = false;
                    pd.slip_force[p] = [0.0; 3];
                    pd.s_iter[p] = pd.s0[p];
                }
            }
        }
        (changed, flipped)
    }

    /// A hash of every contact's open/closed/slip state (chatter detection).
    pub(super) fn contact_state_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for pd in &self.pairs {
            for (c, s) in pd.closed.iter().zip(&pd.slip) {
                h ^= (*c as u64) | ((*s as u64) << 1);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
        h
    }

    /// End of frame: turn slip and separation into shear offsets (so the
    /// next frame starts from this one's contact forces), and write the
    /// pair forces into the shared state for snapshots.
    pub(super) fn commit(&mut self, dem: &mut Dem) {
        for d in 0..3 {
            for p in 0..self.n {
                if !self.slot_exists(d, p) {
                    continue;
                }
                let f = self.pair_forces(dem, d, p);
                let cb_holds = self.cb.is_some() && dem.bonds.dirs[d].intact[p];
                let pd = &mut self.pairs[d];
                if !cb_holds {
                    if !pd.closed[p] {
                        // The dynamic engine resets the shear of a separated contact.
                        pd.s0[p] = f.delta_s;
                    } else if pd.slip[p] && self.ks > 0.0 {
                        // The elastic law from here on gives the slip force.
                        pd.s0[p] = add(f.delta_s, scale(pd.slip_force[p], 1.0 / self.ks));
                    } else {
                        pd.s0[p] = pd.s_iter[p];
                    }
                    pd.s_iter[p] = pd.s0[p];
                    pd.slip[p] = false;
                    pd.slip_force[p] = [0.0; 3];
                }
                let b = &mut dem.bonds.dirs[d];
                b.contact_shear_n[p] = f.contact_shear;
                b.bond_shear_n[p] = f.bond_shear;
                b.bond_moment_nm[p] = f.bond_moment;
                b.force_n[p] = f.force;
                b.moment_lower_nm[p] = f.moment_lower;
                b.moment_upper_nm[p] = f.moment_upper;
            }
        }
        for v in dem.particles.velocity_m_s.iter_mut() {
            *v = [0.0; 3];
        }
        for w in dem.particles.angular_velocity_rad_s.iter_mut() {
            *w = [0.0; 3];
        }
    }
}
