//! Frames of a recording and the state at each: the frame list, capillary
//! forces rebuilt from keyframes and sparse updates, and "latest at or
//! before frame N" lookups for the decimated records (snapshots, throat
//! saturations).

use protocol::{BondBreak, DryingPeriod, ForceFrame, ForceUpdate};

use crate::recording::Recording;
use crate::{InspectError, Result};

/// What every consumer of a frame needs to place it in the drying run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameInfo {
    pub seq: u64,
    pub time_s: f64,
    /// Network saturation.
    pub saturation: f64,
    /// `None` when the recording has neither force frames nor stats.
    pub normalised_rate: Option<f64>,
    pub period: Option<DryingPeriod>,
}

/// The frames of `rec` in seq order, from the first of /pnm/forces,
/// /pnm/stats, /dem/equilibrium, /dem/crack_counts that the recording has.
pub fn frames(rec: &Recording) -> Vec<FrameInfo> {
    let mut out: Vec<FrameInfo> = if !rec.forces.is_empty() {
        rec.forces
            .iter()
            .map(|f| FrameInfo {
                seq: f.seq,
                time_s: f.time_s,
                saturation: f.saturation,
                normalised_rate: Some(f.normalised_rate),
                period: Some(f.period),
            })
            .collect()
    } else if !rec.stats.is_empty() {
        rec.stats
            .iter()
            .map(|s| FrameInfo {
                seq: s.seq,
                time_s: s.time_s,
                saturation: s.saturation,
                normalised_rate: Some(s.normalised_rate),
                period: Some(s.period),
            })
            .collect()
    } else if !rec.equilibrium.is_empty() {
        rec.equilibrium
            .iter()
            .map(|e| FrameInfo {
                seq: e.frame_seq,
                time_s: e.time_s,
                saturation: e.saturation,
                normalised_rate: None,
                period: None,
            })
            .collect()
    } else {
        rec.crack_counts
            .iter()
            .map(|c| FrameInfo {
                seq: c.frame_seq,
                time_s: c.time_s,
                saturation: c.saturation,
                normalised_rate: None,
                period: None,
            })
            .collect()
    };
    out.sort_by_key(|f| f.seq);
    out.dedup_by_key(|f| f.seq);
    out
}

/// Indices into `frames` of every `every`-th frame, always with the last.
pub fn decimate(count: usize, every: usize) -> Vec<usize> {
    let every = every.max(1);
    let mut out: Vec<usize> = (0..count).step_by(every).collect();
    if count > 0 && out.last() != Some(&(count - 1)) {
        out.push(count - 1);
    }
    out
}

/// The first frame whose network saturation is at or below `target`.
pub fn frame_at_saturation(frames: &[FrameInfo], target: f64) -> Option<&FrameInfo> {
    frames.iter().find(|f| f.saturation <= target)
}

/// The last item with `key(item) <= seq` in items sorted by `key`.
pub fn latest_at<T>(items: &[T], seq: u64, key: impl Fn(&T) -> u64) -> Option<&T> {
    let n = items.partition_point(|x| key(x) <= seq);
    n.checked_sub(1).map(|i| &items[i])
}

/// Breaks recorded in frames up to and including `seq` (breaks sorted by frame).
pub fn breaks_up_to(breaks: &[BondBreak], seq: u64) -> &[BondBreak] {
    &breaks[..breaks.partition_point(|b| b.frame_seq <= seq)]
}

/// Capillary forces frame by frame: keyframes replace the state, sparse
/// updates change the listed particles. A recording without /pnm/forces
/// has zero forces throughout.
pub struct ForceReplay<'a> {
    name: &'a str,
    frames: &'a [ForceFrame],
    next: usize,
    state: Vec<[f64; 3]>,
    keyframe_seen: bool,
}

impl<'a> ForceReplay<'a> {
    pub fn new(rec: &'a Recording) -> Self {
        Self {
            name: &rec.name,
            frames: &rec.forces,
            next: 0,
            state: vec![[0.0; 3]; rec.lattice.particle_count],
            keyframe_seen: false,
        }
    }

    /// Forces once every frame up to and including `seq` is applied. Call
    /// with non-decreasing `seq`.
    pub fn advance_to(&mut self, seq: u64) -> Result<&[[f64; 3]]> {
        while let Some(f) = self.frames.get(self.next).filter(|f| f.seq <= seq) {
            match &f.forces {
                ForceUpdate::Keyframe { force_n } => {
                    self.state.copy_from_slice(force_n);
                    self.keyframe_seen = true;
                }
                ForceUpdate::Sparse { particle, force_n } => {
                    if !self.keyframe_seen {
                        return Err(InspectError::recording(
                            self.name,
                            format!(
                                "/pnm/forces frame {}: a sparse update before any keyframe, \
                                 so the other particles' forces are unknown",
                                f.seq
                            ),
                        ));
                    }
                    for (&p, v) in particle.iter().zip(force_n) {
                        self.state[p as usize] = *v;
                    }
                }
            }
            self.next += 1;
        }
        Ok(&self.state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_first_and_last() {
        assert_eq!(decimate(0, 3), Vec::<usize>::new());
        assert_eq!(decimate(1, 3), vec![0]);
        assert_eq!(decimate(7, 3), vec![0, 3, 6]);
        assert_eq!(decimate(8, 3), vec![0, 3, 6, 7]);
        assert_eq!(decimate(3, 0), vec![0, 1, 2]);
    }

    #[test]
    fn latest_at_finds_the_last_item_not_after() {
        let v = [2u64, 5, 5, 9];
        assert_eq!(latest_at(&v, 1, |x| *x), None);
        assert_eq!(latest_at(&v, 2, |x| *x), Some(&2));
        assert_eq!(latest_at(&v, 8, |x| *x), Some(&5));
        assert_eq!(latest_at(&v, 100, |x| *x), Some(&9));
    }
}
