//! The fluid participant of a coupled run on ranks (`fluid-solver participant --ranks N`, or an MPI
//! job): rank 0 alone speaks to the coupler; the structure's start it reads from the solid (or the
//! checkpoint the coupler restarts it from) goes to the other ranks in one message, after which all
//! build their part of the fluid together and the others follow rank 0's
//! [`Driven`](super::driven::Driven) backend window by window.

use std::path::PathBuf;

use sph_core::{Real, Vect};

use super::driven::Driven;
use super::fluid::{RankError, RankFluid, REBALANCE_EVERY};
use super::Comm;
use crate::checkpoint as ckpt;
use crate::participant::Start;
use crate::setup::Setup;
use crate::state::{FluidState, StructureMotion};

/// What rank 0 sends: a fresh start's structure state and mass scales, or a restart's mass scales and
/// checkpoint (which the others read themselves: it is the whole state, and on the file system
/// every rank reads the case from).
#[derive(Debug, PartialEq)]
enum Begin<const D: usize> {
    Fresh {
        motion: StructureMotion<D>,
        scale: Vec<Real>,
    },
    Restored {
        scale: Vec<Real>,
        from: PathBuf,
    },
}

fn put_reals(b: &mut Vec<u8>, v: &[Real]) {
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
}

impl<const D: usize> Begin<D> {
    fn encode(&self) -> Vec<u8> {
        let mut b = Vec::new();
        match self {
            Begin::Fresh { motion, scale } => {
                debug_assert_eq!(motion.len(), scale.len(), "one scale per particle");
                b.push(0);
                b.extend_from_slice(&(scale.len() as u32).to_le_bytes());
                put_reals(&mut b, scale);
                for k in 0..motion.len() {
                    put_reals(&mut b, motion.pos[k].as_slice());
                    put_reals(&mut b, motion.vel[k].as_slice());
                    put_reals(&mut b, motion.acc[k].as_slice());
                }
            }
            Begin::Restored { scale, from } => {
                use std::os::unix::ffi::OsStrExt;
                b.push(1);
                b.extend_from_slice(&(scale.len() as u32).to_le_bytes());
                put_reals(&mut b, scale);
                b.extend_from_slice(from.as_os_str().as_bytes());
            }
        }
        b
    }

    fn decode(b: &[u8]) -> Option<Self> {
        let word = |k: usize| b.get(k..k + 4).map(|w| <[u8; 4]>::try_from(w).unwrap());
        let n = u32::from_le_bytes(word(1)?) as usize;
        let reals = |from: usize, count: usize| -> Option<Vec<Real>> {
            (0..count)
                .map(|k| word(from + 4 * k).map(Real::from_le_bytes))
                .collect()
        };
        let scale = reals(5, n)?;
        let rest = 5 + 4 * n;
        match b.first()? {
            0 => {
                let values = reals(rest, 3 * D * n)?;
                if b.len() != rest + 4 * 3 * D * n {
                    return None;
                }
                let mut motion = StructureMotion::default();
                for rec in values.chunks_exact(3 * D) {
                    motion.pos.push(Vect::<D>::from_column_slice(&rec[..D]));
                    motion
                        .vel
                        .push(Vect::<D>::from_column_slice(&rec[D..2 * D]));
                    motion.acc.push(Vect::<D>::from_column_slice(&rec[2 * D..]));
                }
                Some(Begin::Fresh { motion, scale })
            }
            1 => {
                use std::os::unix::ffi::OsStrExt;
                let from = PathBuf::from(std::ffi::OsStr::from_bytes(b.get(rest..)?));
                Some(Begin::Restored { scale, from })
            }
            _ => None,
        }
    }
}

/// This rank's part of the fluid from the start (every rank at once: the construction is
/// collective).
fn build<const D: usize, C: Comm>(
    setup: &Setup<D>,
    start: Start<D>,
    comm: C,
) -> Result<RankFluid<D, C>, RankError> {
    let params = setup.params.clone();
    match start {
        Start::Fresh { motion, scale } => RankFluid::with_structure(
            comm,
            params,
            FluidState::at_rest(setup.fluid.clone(), setup.params.rho0),
            setup.walls.clone(),
            (&motion, &scale),
            setup.domain,
            REBALANCE_EVERY,
        ),
        Start::Restored {
            fluid,
            walls,
            scale,
            ..
        } => RankFluid::restore(
            comm,
            params,
            fluid,
            walls,
            (scale.len(), &scale),
            setup.domain,
            REBALANCE_EVERY,
        ),
    }
}

/// Rank 0: sends `start` to the other ranks, then builds its part with them; the backend of the
/// participant's window loop.
pub fn send_start<const D: usize, C: Comm>(
    setup: &Setup<D>,
    start: Start<D>,
    mut comm: C,
) -> Result<Driven<D, C>, RankError> {
    let begin = match &start {
        Start::Fresh { motion, scale } => Begin::Fresh {
            motion: motion.clone(),
            scale: scale.clone(),
        },
        Start::Restored { scale, from, .. } => Begin::Restored {
            scale: scale.clone(),
            from: from.clone(),
        },
    };
    let bytes = begin.encode();
    let send = (0..comm.size())
        .map(|r| if r == 0 { Vec::new() } else { bytes.clone() })
        .collect();
    comm.all_to_all(send)?;
    Ok(Driven::new(build(setup, start, comm)?))
}

/// A rank other than 0: waits for rank 0's start, builds its part with the others, then follows rank
/// 0 until the run ends.
pub fn follow_start<const D: usize, C: Comm>(setup: &Setup<D>, mut comm: C) -> anyhow::Result<()> {
    let got = comm.all_to_all(vec![Vec::new(); comm.size()])?;
    let begin = Begin::<D>::decode(&got[0]).ok_or(RankError::Corrupt {
        rank: 0,
        len: got[0].len(),
        record: 1,
    })?;
    let start = match begin {
        Begin::Fresh { motion, scale } => Start::Fresh { motion, scale },
        Begin::Restored { scale, from } => {
            let r = ckpt::read::<D>(
                &from,
                &ckpt::case_hash(&setup.case),
                setup.fluid.len(),
                setup.walls.len() + scale.len(),
            )?;
            Start::Restored {
                fluid: r.fluid,
                walls: r.walls,
                phase: r.steps_since_reorder,
                scale,
                from,
            }
        }
    };
    build(setup, start, comm)?.follow(&crate::probes::Probe::of_case(setup))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_round_trip() {
        let fresh = Begin::<2>::Fresh {
            motion: StructureMotion {
                pos: vec![Vect::<2>::new(1.0, 2.0), Vect::<2>::new(3.0, 4.0)],
                vel: vec![Vect::<2>::new(0.5, 0.0); 2],
                acc: vec![Vect::<2>::new(0.0, -1.0); 2],
            },
            scale: vec![1.0, 0.25],
        };
        let b = fresh.encode();
        assert_eq!(Begin::decode(&b), Some(fresh));
        assert_eq!(Begin::<2>::decode(&b[..b.len() - 1]), None);
        let restored = Begin::<3>::Restored {
            scale: vec![],
            from: PathBuf::from("out/checkpoints/fluid_w000100.ckpt"),
        };
        assert_eq!(Begin::decode(&restored.encode()), Some(restored));
        assert_eq!(Begin::<2>::decode(&[2, 0, 0, 0, 0]), None);
        assert_eq!(Begin::<2>::decode(&[]), None);
    }
}
