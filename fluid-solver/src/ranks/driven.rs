//! A run on ranks driven by rank 0's stepping loop: rank 0 runs the same loop as a run without ranks
//! (`crate::run::run_with`: time steps, probes, outputs, checkpoints, the summary) with a [`Driven`]
//! backend, which tells the other ranks what to do before doing its part of it; the other ranks
//! [`RankFluid::follow`]. Only rank 0 writes files.

use sph_core::{Real, Vect};

use super::fluid::{RankError, RankFluid};
use super::Comm;
use crate::backend::{FluidBackend, MovingWalls, StepStats};
use crate::state::{FluidState, StructureMotion, WallState};

/// What rank 0 tells the others to do next.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Command<const D: usize> {
    /// A step of `dt`.
    Step(Real),
    /// Send the particles to rank 0.
    Gather,
    /// Gravity from the next step on.
    Gravity(Vect<D>),
    /// The run is over.
    Stop,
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
                for c in g.iter() {
                    b.extend_from_slice(&c.to_le_bytes());
                }
            }
            Command::Stop => b.push(3),
        }
        b
    }

    fn decode(b: &[u8]) -> Option<Self> {
        let real = |k: usize| {
            b.get(1 + 4 * k..5 + 4 * k)
                .map(|w| Real::from_le_bytes(w.try_into().unwrap()))
        };
        match (b.first()?, b.len()) {
            (0, 5) => Some(Command::Step(real(0)?)),
            (1, 1) => Some(Command::Gather),
            (2, n) if n == 1 + 4 * D => {
                let mut g = Vect::<D>::zeros();
                for k in 0..D {
                    g[k] = real(k)?;
                }
                Some(Command::Gravity(g))
            }
            (3, 1) => Some(Command::Stop),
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
    /// `Driven` dropped), or a rank stops.
    pub fn follow(mut self) -> Result<(), RankError> {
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
}

impl<const D: usize, C: Comm> Driven<D, C> {
    /// Rank 0's fluid, driving the others.
    pub fn new(f: RankFluid<D, C>) -> Self {
        debug_assert_eq!(f.rank(), 0, "rank 0 drives");
        Self {
            f,
            gathered: Default::default(),
            failure: None,
        }
    }

    fn keep(&mut self, e: RankError) {
        if self.failure.is_none() {
            self.failure = Some(e);
        }
    }
}

impl<const D: usize, C: Comm> Drop for Driven<D, C> {
    /// Ends the others' [`RankFluid::follow`].
    fn drop(&mut self) {
        let _ = self.f.command(Command::Stop);
    }
}

impl<const D: usize, C: Comm> FluidBackend<D> for Driven<D, C> {
    fn describe(&self) -> String {
        format!(
            "cpu on {} ranks (rayon, {} threads on rank 0)",
            self.f.ranks(),
            rayon::current_num_threads()
        )
    }

    fn step(&mut self, dt: Real) -> StepStats {
        if self.failure.is_none() {
            match self
                .f
                .command(Command::Step(dt))
                .and_then(|_| self.f.step(dt))
            {
                Ok(s) => return s,
                Err(e) => self.keep(e),
            }
        }
        StepStats {
            u_max: Real::NAN,
            a_max: Real::NAN,
        }
    }

    fn stats(&self) -> StepStats {
        self.f.stats()
    }

    fn failure(&mut self) -> Option<anyhow::Error> {
        self.failure.take().map(anyhow::Error::from)
    }

    fn set_gravity(&mut self, g: Vect<D>) {
        if let Err(e) = self.f.command(Command::Gravity(g)) {
            self.keep(e);
        }
        self.f.set_gravity(g);
    }

    /// Rank 0 writes the checkpoint of the whole state; the order of the particles within a cell is
    /// by id, so the run goes on the same from the saved state alone, on any number of ranks.
    fn reorder_phase(&self) -> Option<u32> {
        Some(0)
    }

    /// Every rank's particles in id order, and the walls (kept from the last gather if a rank has
    /// stopped; see `FluidBackend::failure`).
    fn state(&mut self) -> (&FluidState<D>, &WallState<D>) {
        if self.failure.is_none() {
            match self
                .f
                .command(Command::Gather)
                .and_then(|_| self.f.gather(0))
            {
                Ok(Some(g)) => self.gathered = g,
                Ok(None) => unreachable!("rank 0 gathers"),
                Err(e) => self.keep(e),
            }
        }
        (&self.gathered.0, &self.gathered.1)
    }
}

/// A run on ranks has no moving walls (refused before it starts): no structure.
impl<const D: usize, C: Comm> MovingWalls<D> for Driven<D, C> {
    fn structure_count(&self) -> usize {
        0
    }

    fn begin_structure_window(&mut self, base: &StructureMotion<D>) {
        debug_assert!(base.is_empty(), "no structure on ranks");
    }

    fn step_coupled(&mut self, dt: Real, _tau: Real) -> StepStats {
        self.step(dt)
    }

    fn structure_forces(&mut self, out: &mut Vec<Vect<D>>) {
        out.clear();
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
        ] {
            assert_eq!(Command::decode(&c.encode()), Some(c));
        }
        assert_eq!(Command::<2>::decode(&[0, 1]), None);
        assert_eq!(Command::<2>::decode(&[]), None);
    }
}
