//! Applying a force frame onto the current state. A keyframe replaces every
//! particle's capillary force; a sparse update replaces only the listed
//! ones, the others keep their last value. The frame is validated *before*
//! anything changes, so a bad frame leaves the state of the last good one.

use protocol::{ForceFrame, ForceUpdate, RecordingHeader};

use crate::error::DemError;
use crate::lattice::Lattice;
use crate::vec3::V3;

/// Check a recording header against what the consumer can rebuild.
pub fn lattice_from_header(h: &RecordingHeader) -> Result<Lattice, DemError> {
    if h.protocol.major != protocol::PROTOCOL_VERSION.major {
        return Err(DemError::Recording(format!(
            "protocol major version {} (this build reads {})",
            h.protocol.major,
            protocol::PROTOCOL_VERSION.major
        )));
    }
    if h.incidence_convention != protocol::INCIDENCE_CONVENTION {
        return Err(DemError::Recording(format!(
            "incidence convention {:?} (this build knows {:?})",
            h.incidence_convention,
            protocol::INCIDENCE_CONVENTION
        )));
    }
    if h.units != "SI" {
        return Err(DemError::Recording(format!(
            "units {:?} (expected \"SI\")",
            h.units
        )));
    }
    let dims = h.lattice.map(|v| v as usize);
    let lattice = Lattice::new(dims, h.particle_radius_m)?;
    if lattice.particle_count != h.particle_count as usize {
        return Err(DemError::Recording(format!(
            "header says {} particles but lattice {:?} has {}",
            h.particle_count, h.lattice, lattice.particle_count
        )));
    }
    if lattice.bond_count() != h.bond_count as usize {
        return Err(DemError::Recording(format!(
            "header says {} bonds but lattice {:?} has {}",
            h.bond_count,
            h.lattice,
            lattice.bond_count()
        )));
    }
    Ok(lattice)
}

fn check_force(frame: u64, particle: usize, f: &[f64; 3]) -> Result<(), DemError> {
    if f.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(DemError::BadFrame {
            frame,
            reason: format!("particle {particle}: force {f:?} N is not finite"),
        })
    }
}

/// Validate `frame` for `n` particles and write its forces into `forces`.
pub fn apply(frame: &ForceFrame, forces: &mut [V3]) -> Result<(), DemError> {
    let n = forces.len();
    let seq = frame.seq;
    match &frame.forces {
        ForceUpdate::Keyframe { force_n } => {
            if force_n.len() != n {
                return Err(DemError::BadFrame {
                    frame: seq,
                    reason: format!(
                        "keyframe has {} particle forces, the lattice has {n} particles",
                        force_n.len()
                    ),
                });
            }
            for (p, f) in force_n.iter().enumerate() {
                check_force(seq, p, f)?;
            }
            forces.copy_from_slice(force_n);
        }
        ForceUpdate::Sparse { particle, force_n } => {
            if particle.len() != force_n.len() {
                return Err(DemError::BadFrame {
                    frame: seq,
                    reason: format!(
                        "sparse update lists {} particles but {} forces",
                        particle.len(),
                        force_n.len()
                    ),
                });
            }
            for (&p, f) in particle.iter().zip(force_n) {
                if p as usize >= n {
                    return Err(DemError::BadFrame {
                        frame: seq,
                        reason: format!("particle {p} does not exist (the lattice has {n})"),
                    });
                }
                check_force(seq, p as usize, f)?;
            }
            for (&p, f) in particle.iter().zip(force_n) {
                forces[p as usize] = *f;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::DryingPeriod;

    fn frame(forces: ForceUpdate) -> ForceFrame {
        ForceFrame {
            seq: 7,
            time_s: 1.0,
            saturation: 0.5,
            evaporation_rate_kg_s: 0.0,
            normalised_rate: 1.0,
            surface_wet_fraction: 1.0,
            period: DryingPeriod::First,
            forces,
        }
    }

    #[test]
    fn sparse_updates_apply_onto_the_last_state() {
        let mut f = vec![[1.0, 0.0, 0.0]; 3];
        apply(
            &frame(ForceUpdate::Sparse {
                particle: vec![1],
                force_n: vec![[0.0, 2.0, 0.0]],
            }),
            &mut f,
        )
        .unwrap();
        assert_eq!(f, vec![[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [1.0, 0.0, 0.0]]);
    }

    #[test]
    fn bad_frames_name_frame_and_particle_and_change_nothing() {
        let mut f = vec![[1.0, 0.0, 0.0]; 3];
        let e = apply(
            &frame(ForceUpdate::Keyframe {
                force_n: vec![[0.0; 3], [f64::NAN, 0.0, 0.0], [0.0; 3]],
            }),
            &mut f,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("frame 7") && e.contains("particle 1"), "{e}");
        assert_eq!(f, vec![[1.0, 0.0, 0.0]; 3]);
        let e = apply(
            &frame(ForceUpdate::Keyframe {
                force_n: vec![[0.0; 3]; 2],
            }),
            &mut f,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("frame 7") && e.contains("2 particle forces"),
            "{e}"
        );
        let e = apply(
            &frame(ForceUpdate::Sparse {
                particle: vec![9],
                force_n: vec![[0.0; 3]],
            }),
            &mut f,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("particle 9"), "{e}");
    }
}
