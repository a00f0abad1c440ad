//! A run on ranks driven by rank 0's stepping loop: rank 0 runs the same loop as a run without ranks
//! (`crate::run::run_with`: time steps, probes, outputs, checkpoints, the summary) with a [`Driven`]
//! backend, which tells the other ranks what to do before doing its part of it; the other ranks
//! [`RankFluid::follow`]. Only rank 0 writes files.

use sph_core::{Real, Vect};

use super::fluid::{RankError, RankFluid};
use super::Comm;
use crate::backend::{CoupledFluid, FluidBackend, MovingWalls, StepStats};
use crate::physics::params::FluidParams;
use crate::probes::Probe;
use crate::state::{FluidState, StructureMotion, WallState};
use sph_core::lattice::Aabb;

/// What rank 0 tells the others to do next.
#[derive(Clone, Debug, PartialEq)]
enum Command<const D: usize> {
    /// A step of `dt`.
    Step(Real),
    /// Send the particles to rank 0.
    Gather,
    /// Gravity from the next step on.
    Gravity(Vect<D>),
    /// The run is over.
    Stop,
    /// The moving walls' state at a window's start.
    Structure(StructureMotion<D>),
    /// A step of `dt` with the moving walls `tau` into the window.
    StepCoupled(Real, Real),
    /// Send the forces on the moving walls to rank 0.
    Forces,
    /// Keep the state (a coupled window's start).
    Save,
    /// Back to the state kept.
    Restore,
    /// Write this rank's piece of the particle output with this path stem.
    Pieces(std::path::PathBuf),
    /// Send rank 0 what the probes read at this time.
    Probes(f64),
}

fn put<const D: usize>(b: &mut Vec<u8>, v: &Vect<D>) {
    for c in v.iter() {
        b.extend_from_slice(&c.to_le_bytes());
    }
}

impl<const D: usize> Command<D> {
    fn encode(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(1 + 4 * D);
        match self {
            Command::Step(dt) => {
                b.push(0);
                b.extend_from_slice(&dt.to_le_bytes());
            }
            Command::Gather => b.push(1),
            Command::Gravity(g) => {
                b.push(2);
                put(&mut b, g);
            }
            Command::Stop => b.push(3),
            Command::Structure(m) => {
                b.push(4);
                for k in 0..m.len() {
                    put(&mut b, &m.pos[k]);
                    put(&mut b, &m.vel[k]);
                    put(&mut b, &m.acc[k]);
                }
            }
            Command::StepCoupled(dt, tau) => {
                b.push(5);
                b.extend_from_slice(&dt.to_le_bytes());
                b.extend_from_slice(&tau.to_le_bytes());
            }
            Command::Forces => b.push(6),
            Command::Save => b.push(7),
            Command::Restore => b.push(8),
            Command::Pieces(stem) => {
                use std::os::unix::ffi::OsStrExt;
                b.push(9);
                b.extend_from_slice(stem.as_os_str().as_bytes());
            }
            Command::Probes(t) => {
                b.push(10);
                b.extend_from_slice(&t.to_le_bytes());
            }
        }
        b
    }

    fn decode(b: &[u8]) -> Option<Self> {
        let real = |k: usize| {
            b.get(1 + 4 * k..5 + 4 * k)
                .map(|w| Real::from_le_bytes(w.try_into().unwrap()))
        };
        let vect = |k: usize| -> Option<Vect<D>> {
            let mut v = Vect::<D>::zeros();
            for d in 0..D {
                v[d] = real(k * D + d)?;
            }
            Some(v)
        };
        let record = 4 * 3 * D;
        match (b.first()?, b.len()) {
            (0, 5) => Some(Command::Step(real(0)?)),
            (1, 1) => Some(Command::Gather),
            (2, n) if n == 1 + 4 * D => Some(Command::Gravity(vect(0)?)),
            (3, 1) => Some(Command::Stop),
            (4, n) if (n - 1) % record == 0 => {
                let mut m = StructureMotion::default();
                for k in 0..(n - 1) / record {
                    m.pos.push(vect(3 * k)?);
                    m.vel.push(vect(3 * k + 1)?);
                    m.acc.push(vect(3 * k + 2)?);
                }
                Some(Command::Structure(m))
            }
            (5, 9) => Some(Command::StepCoupled(real(0)?, real(1)?)),
            (6, 1) => Some(Command::Forces),
            (7, 1) => Some(Command::Save),
            (8, 1) => Some(Command::Restore),
            (10, 9) => Some(Command::Probes(f64::from_le_bytes(
                b[1..9].try_into().unwrap(),
            ))),
            (9, _) => {
                use std::os::unix::ffi::OsStrExt;
                Some(Command::Pieces(std::ffi::OsStr::from_bytes(&b[1..]).into()))
            }
            _ => None,
        }
    }
}

impl<const D: usize, C: Comm> RankFluid<D, C> {
    /// Rank 0 sends `cmd` to every rank; the others receive it (their `cmd` is ignored).
    fn command(&mut self, cmd: Command<D>) -> Result<Command<D>, RankError> {
        let root = self.rank() == 0;
        let bytes = if root { cmd.encode() } else { Vec::new() };
        let send = (0..self.ranks())
            .map(|r| {
                if root && r != 0 {
                    bytes.clone()
                } else {
                    Vec::new()
                }
            })
            .collect();
        let got = self.comm_mut().all_to_all(send)?;
        if root {
            return Ok(cmd);
        }
        Command::decode(&got[0]).ok_or(RankError::Corrupt {
            rank: 0,
            len: got[0].len(),
            record: 1,
        })
    }

    /// A rank other than 0: does what rank 0's [`Driven`] tells it until the run ends (rank 0's
    /// `Driven` dropped), or a rank stops; `probes` are the run's (rank 0 samples them from what the
    /// ranks send it).
    pub fn follow(mut self, probes: &[Probe<D>]) -> Result<(), RankError> {
        loop {
            match self.command(Command::Stop)? {
                Command::Step(dt) => {
                    self.step(dt)?;
                }
                Command::Gather => {
                    self.gather(0)?;
                }
                Command::Gravity(g) => self.set_gravity(g),
                Command::Stop => return Ok(()),
                Command::Structure(m) => self.begin_structure_window(&m),
                Command::StepCoupled(dt, tau) => {
                    self.step_coupled(dt, tau)?;
                }
                Command::Forces => {
                    self.structure_forces(0)?;
                }
                Command::Save => self.save_snapshot(),
                Command::Pieces(stem) => match self.write_piece(&stem) {
                    // every rank has learnt of it: rank 0 reports it and ends the run
                    Err(e @ (RankError::Piece { .. } | RankError::PieceElsewhere(_))) => {
                        tracing::error!("{e}")
                    }
                    other => other?,
                },
                Command::Probes(t) => {
                    self.gather_for_probes(probes, t, 0)?;
                }
                Command::Restore => {
                    if !self.restore_snapshot() {
                        return Err(RankError::NoSnapshot);
                    }
                }
            }
        }
    }
}

/// Rank 0's side of a driven run: a backend for the stepping loop. A failure (a rank that stopped)
/// is kept for `FluidBackend::failure` and turns the step's statistics to NaN, which ends the loop.
pub struct Driven<const D: usize, C: Comm> {
    f: RankFluid<D, C>,
    gathered: (FluidState<D>, WallState<D>),
    failure: Option<RankError>,
    /// A collective failed: no more are started (the others may have stopped or be stuck in a
    /// different one), `Stop` included.
    failed: bool,
    /// `gathered` is the current state (no step since the last gather: a probe, an output and a
    /// checkpoint at one time share one gather).
    fresh: bool,
    /// Particle outputs as one VTU piece per rank.
    pieces: bool,
}

impl<const D: usize, C: Comm> Driven<D, C> {
    /// Rank 0's fluid, driving the others.
    pub fn new(f: RankFluid<D, C>) -> Self {
        debug_assert_eq!(f.rank(), 0, "rank 0 drives");
        Self {
            f,
            gathered: Default::default(),
            failure: None,
            failed: false,
            fresh: false,
            pieces: false,
        }
    }

    /// Particle outputs as one VTU piece per rank (each rank writes its own particles and the walls
    /// its part holds) with a `.pvtu` naming them, instead of one file gathered on rank 0.
    pub fn with_pieces(mut self, pieces: bool) -> Self {
        self.pieces = pieces;
        self
    }

    fn keep(&mut self, e: RankError) {
        if !self.failed {
            self.failed = true;
            self.failure = Some(e);
        }
    }

    /// Tells the other ranks `cmd`, then does rank 0's part of it, `part`; `None` (nothing done) once
    /// a collective has failed, or if this one fails (kept for `FluidBackend::failure`).
    fn collective<T>(
        &mut self,
        cmd: Command<D>,
        part: impl FnOnce(&mut RankFluid<D, C>) -> Result<T, RankError>,
    ) -> Option<T> {
        if self.failed {
            return None;
        }
        match self.f.command(cmd).and_then(|_| part(&mut self.f)) {
            Ok(v) => Some(v),
            Err(e) => {
                self.keep(e);
                None
            }
        }
    }
}

/// A step's statistics once a rank has stopped: NaN, which ends the loop.
const STOPPED: StepStats = StepStats {
    u_max: Real::NAN,
    a_max: Real::NAN,
};

impl<const D: usize, C: Comm> Drop for Driven<D, C> {
    /// Ends the others' [`RankFluid::follow`].
    fn drop(&mut self) {
        if !self.failed {
            let _ = self.f.command(Command::Stop);
        }
        let t = self.f.timing();
        if t.steps_s > 0.0 {
            tracing::info!(
                "ranks: rank 0 of {} stepped for {:.2} s: {:.1}% in the exchange before each step, \
                 {:.1}% in messages (the exchange's and the step's reduction, waits included)",
                self.f.ranks(),
                t.steps_s,
                100.0 * t.exchange_s / t.steps_s,
                100.0 * t.messages_s / t.steps_s
            );
        }
    }
}

impl<const D: usize, C: Comm> FluidBackend<D> for Driven<D, C> {
    fn describe(&self) -> String {
        format!(
            "cpu on {} ranks (rayon, {} threads on rank 0, {})",
            self.f.ranks(),
            rayon::current_num_threads(),
            sph_core::isa::active()
        )
    }

    fn step(&mut self, dt: Real) -> StepStats {
        self.fresh = false;
        self.collective(Command::Step(dt), |f| f.step(dt))
            .unwrap_or(STOPPED)
    }

    fn stats(&self) -> StepStats {
        self.f.stats()
    }

    fn failure(&mut self) -> Option<anyhow::Error> {
        self.failure.take().map(anyhow::Error::from)
    }

    fn set_gravity(&mut self, g: Vect<D>) {
        self.collective(Command::Gravity(g), |_| Ok(()));
        self.f.set_gravity(g);
    }

    /// Rank 0 writes the checkpoint of the whole state; the order of the particles within a cell is
    /// by id, so the run goes on the same from the saved state alone, on any number of ranks.
    fn reorder_phase(&self) -> Option<u32> {
        Some(0)
    }

    fn write_pieces(&mut self, stem: &std::path::Path) -> Option<anyhow::Result<usize>> {
        if !self.pieces {
            return None;
        }
        let was_failed = self.failed;
        // a piece not written is no failed collective: the ranks agree on it and go on following,
        // and the run ends as after any failed output
        let written = self.collective(Command::Pieces(stem.to_path_buf()), |f| {
            match f.write_piece(stem) {
                Err(e @ (RankError::Piece { .. } | RankError::PieceElsewhere(_))) => Ok(Err(e)),
                other => other.map(Ok),
            }
        });
        Some(match written {
            Some(Ok(())) => Ok(self.f.ranks()),
            Some(Err(e)) => Err(e.into()),
            None => match (&self.failure, was_failed) {
                (Some(e), false) => Err(anyhow::anyhow!(e.to_string())),
                _ => Err(anyhow::anyhow!(
                    "a rank has stopped: no pieces written for {}",
                    stem.display()
                )),
            },
        })
    }

    /// From what the probes read, gathered from the ranks; `None` where the whole state is gathered
    /// already (an output or a checkpoint at this time), or a rank has stopped.
    fn sample_probes(
        &mut self,
        probes: &[Probe<D>],
        params: &FluidParams<D>,
        domain: &Aabb<D>,
        t: f64,
    ) -> Option<Vec<f64>> {
        if self.fresh {
            return None;
        }
        let (f, w) = self.collective(Command::Probes(t), |f| {
            f.gather_for_probes(probes, t, 0)
                .map(|g| g.expect("rank 0 gathers"))
        })?;
        Some(Probe::sample_all(probes, &f, &w, params, domain, t))
    }

    /// Every rank's particles in id order, and the walls (kept from the last gather if a rank has
    /// stopped; see `FluidBackend::failure`).
    fn state(&mut self) -> (&FluidState<D>, &WallState<D>) {
        if !self.fresh {
            let gathered = self.collective(Command::Gather, |f| {
                f.gather(0).map(|g| g.expect("rank 0 gathers"))
            });
            if let Some(g) = gathered {
                self.gathered = g;
                self.fresh = true;
            }
        }
        (&self.gathered.0, &self.gathered.1)
    }
}

/// The moving walls on every rank: their state broadcast at each window's start, the forces on
/// them gathered from the ranks whose parts hold them.
impl<const D: usize, C: Comm> MovingWalls<D> for Driven<D, C> {
    fn structure_count(&self) -> usize {
        self.f.structure_count()
    }

    fn begin_structure_window(&mut self, base: &StructureMotion<D>) {
        self.collective(Command::Structure(base.clone()), |_| Ok(()));
        self.f.begin_structure_window(base);
    }

    fn step_coupled(&mut self, dt: Real, tau: Real) -> StepStats {
        self.fresh = false;
        self.collective(Command::StepCoupled(dt, tau), |f| f.step_coupled(dt, tau))
            .unwrap_or(STOPPED)
    }

    fn structure_forces(&mut self, out: &mut Vec<Vect<D>>) {
        out.clear();
        if let Some(f) = self.collective(Command::Forces, |f| {
            f.structure_forces(0).map(|g| g.expect("rank 0 gathers"))
        }) {
            *out = f;
        }
    }
}

/// An implicit scheme's window on ranks: every rank keeps its own state at the window's start and
/// goes back to it (rank 0's snapshot is only the token of that).
impl<const D: usize, C: Comm> CoupledFluid<D> for Driven<D, C> {
    type Snapshot = ();

    fn save_snapshot(&mut self) {
        self.collective(Command::Save, |_| Ok(()));
        self.f.save_snapshot();
    }

    fn restore_snapshot(&mut self, _: &()) {
        self.fresh = false;
        self.collective(Command::Restore, |_| Ok(()));
        if !self.f.restore_snapshot() {
            self.keep(RankError::NoSnapshot);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_round_trip() {
        for c in [
            Command::<3>::Step(1.5e-5),
            Command::Gather,
            Command::Gravity(Vect::<3>::new(0.0, 0.0, -9.81)),
            Command::Stop,
            Command::Structure(StructureMotion {
                pos: vec![Vect::<3>::new(1.0, 2.0, 3.0), Vect::<3>::new(4.0, 5.0, 6.0)],
                vel: vec![Vect::<3>::new(0.5, 0.0, 0.0); 2],
                acc: vec![Vect::<3>::new(0.0, 0.0, -1.0); 2],
            }),
            Command::StepCoupled(1e-5, 2e-5),
            Command::Forces,
            Command::Save,
            Command::Restore,
            Command::Pieces("out/fluid/fluid_00012".into()),
            Command::Probes(0.125),
        ] {
            assert_eq!(Command::decode(&c.encode()), Some(c.clone()));
        }
        assert_eq!(Command::<2>::decode(&[0, 1]), None);
        assert_eq!(Command::<2>::decode(&[]), None);
    }
}
