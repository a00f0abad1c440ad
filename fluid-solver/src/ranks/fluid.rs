//! The CPU fluid on one rank of a domain decomposition (`docs/ranks.md`).
//!
//! The fluid is split among the ranks by recursive coordinate bisection (`sph_core::decomp`) of the
//! particles' positions; a particle belongs to the rank whose part holds it. Each rank holds its own
//! particles and copies of every other rank's particles within [`halo_supports`] kernel supports of
//! its part (its halo), and steps all of them with [`CpuFluid`], with the wall particles within the
//! halo and one support more.
//!
//! Once per step, before it, each rank sends the full state of its particles to the ranks whose halo
//! they lie in, and drops its old halo: one exchange per step. The halo is wide enough that one step
//! of the whole local set gives every particle that is its rank's after the step the values of a run
//! without ranks (the chain of a step's sums reaches two to four supports, see [`halo_supports`]); the halo's
//! outer layers go wrong during the step and are replaced at the next exchange. A particle that
//! crosses into another rank's part is already in that rank's halo, so ownership moves with the
//! positions and no separate migration is needed. Every so often the cuts are recomputed from all
//! positions (rebalancing).
//!
//! Every rank holds its particles in cell order and, within a cell, by id, so the sums over each
//! particle's neighbours are taken in the same order whatever the rank count: a run gives the same
//! bits on 1, 2 or 3 ranks (tested). A run through [`CpuFluid`] alone orders the particles within a
//! cell by their history instead, and agrees to round-off.

use rayon::prelude::*;
use sph_core::decomp::{DecompError, Decomposition};
use sph_core::grid::CellGrid;
use sph_core::lattice::Aabb;
use sph_core::{Real, Vect};

use super::{Comm, CommError};
use crate::backend::MovingWalls as _;
use crate::backend::StepStats;
use crate::case::{DensityMethod, PressureGradient, Shifting, StructurePressure, WallPressure};
use crate::cpu::CpuFluid;
use crate::physics::params::FluidParams;
use crate::probes::{Footprint, Probe};
use crate::state::{FluidState, StructureMotion, WallState};

/// The halo's width in kernel supports `s` for `params`: the reach of a step's chain of sums plus
/// [`MAX_MOVE`]. A particle's acceleration after a step depends on the drifted positions within
/// `2 s` of it (its neighbours' densities, and the walls' near it, which are sums over positions),
/// one support more with the Adami wall pressure (the walls' pressures are sums of the nearby fluid's
/// pressures) and one more with the corrected gradient (its neighbours' correction matrices are
/// sums of the densities near them). The particles that are a rank's after the step lie within
/// [`MAX_MOVE`] of its part. (Measured on the dam break: the default options' runs on 2 and 3 ranks
/// differ from one rank's with a halo of 1 support and agree with 2.5; with the corrected gradient,
/// Adami walls and the Riemann solver they differ with 2.5 and agree with 3.5 and 4.5.)
/// With a `structure` (moving walls), its Adami pressure (`fluid.numerics.structure_pressure`, the
/// default) counts as the walls'.
pub fn halo_supports<const D: usize>(params: &FluidParams<D>, structure: bool) -> Real {
    let adami = params.wall_pressure == WallPressure::Adami
        || (structure && params.structure_pressure == StructurePressure::Adami);
    let corrected = params.pressure_gradient == PressureGradient::Corrected;
    2.0 + Real::from(u8::from(adami)) + Real::from(u8::from(corrected)) + MAX_MOVE
}

/// The largest displacement of a particle in one step, in kernel supports, that the halo allows
/// (checked before every step; an explicit step moves a particle a small fraction of `h`).
pub const MAX_MOVE: Real = 0.5;

/// Steps between rebalancing cuts, by default.
pub const REBALANCE_EVERY: u32 = 200;

/// Whether the decomposition carries `params`' options (an error naming the first case key it does
/// not).
pub fn check_supported<const D: usize>(params: &FluidParams<D>) -> Result<(), RankError> {
    if params.density == DensityMethod::Continuity {
        return Err(RankError::Unsupported {
            key: "fluid.numerics.density",
            value: "continuity",
            why: "the density is advanced from the neighbour lists of the step before, which the \
                  exchange replaces",
        });
    }
    if params.shifting == Shifting::DeltaPlus {
        return Err(RankError::Unsupported {
            key: "fluid.numerics.shifting",
            value: "delta-plus",
            why: "the shift is taken from the neighbour lists of the step before, which the \
                  exchange replaces",
        });
    }
    Ok(())
}

/// Why a run on ranks stops.
#[derive(Debug, thiserror::Error)]
pub enum RankError {
    /// A collective operation failed (a rank stopped).
    #[error(transparent)]
    Comm(#[from] CommError),
    /// The fluid cannot be split among the ranks.
    #[error("the fluid cannot be split among the ranks")]
    Decomp(#[from] DecompError),
    /// An option the decomposition does not carry yet.
    #[error("{key} = \"{value}\" is not supported on ranks yet: {why}")]
    Unsupported {
        /// The case key.
        key: &'static str,
        /// Its value.
        value: &'static str,
        /// What is missing.
        why: &'static str,
    },
    /// A step would move a particle further than the halo allows.
    #[error(
        "a particle would move {moved:.3e} m in one step, more than the halo allows ({limit:.3e} m): \
         the flow has blown up or the time step is too large"
    )]
    TooFast {
        /// The largest displacement, m.
        moved: Real,
        /// [`MAX_MOVE`] supports, m.
        limit: Real,
    },
    /// The ranks together own another number of particles than the run has (a bug).
    #[error("the ranks own {found} particles, the run has {total}")]
    Lost {
        /// Particles owned.
        found: usize,
        /// Particles in the run.
        total: usize,
    },
    /// A window was to be repeated from a snapshot that was never taken (a bug).
    #[error("a window was to be repeated, but no snapshot of its start was kept")]
    NoSnapshot,
    /// A rank could not write its piece of a particle output.
    #[error("rank {rank} cannot write {path}: {source}")]
    Piece {
        /// The rank.
        rank: usize,
        /// The piece's file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Another rank could not write its piece (its own error names the file).
    #[error("rank {0} could not write its piece of the particle output")]
    PieceElsewhere(usize),
    /// A buffer that is not a whole number of records.
    #[error("rank {rank} sent {len} bytes, not a whole number of {record}-byte records")]
    Corrupt {
        /// The sender.
        rank: usize,
        /// The buffer's length.
        len: usize,
        /// The record's length.
        record: usize,
    },
}

/// The CPU fluid on one rank (see the module's documentation).
pub struct RankFluid<const D: usize, C: Comm> {
    comm: C,
    decomp: Decomposition<D>,
    inner: CpuFluid<D>,
    /// Fluid particles over all ranks.
    total: usize,
    /// The halo's width, m.
    halo: Real,
    rebalance_every: u32,
    steps_since_balance: u32,
    /// The global statistics of the current state.
    last: StepStats,
    /// Every fixed wall particle's position (in cell order: their global indices; the moving walls
    /// follow them).
    wall_pos: Vec<Vect<D>>,
    /// The global index of each of this rank's wall particles (those within the halo and one
    /// support of its part).
    wall_ids: Vec<u32>,
    /// The neighbour grid's box.
    domain: Aabb<D>,
    /// Moving wall particles (after the fixed walls, on every rank).
    n_structure: usize,
    /// Each moving wall particle's mass over the fluid's (empty: all 1).
    structure_scale: Vec<Real>,
    /// The state at a coupled window's start ([`RankFluid::save_snapshot`]).
    snapshot: Option<Box<Snapshot<D>>>,
    /// Where the steps' time went.
    timing: RankTiming,
}

/// Seconds of a rank's steps spent on the decomposition, for the log at the end of a run.
#[derive(Clone, Copy, Debug, Default)]
pub struct RankTiming {
    /// The whole of each step (exchange, step, reduction).
    pub steps_s: f64,
    /// The exchange before each step: packing, the message, unpacking and the sort into rank order.
    pub exchange_s: f64,
    /// The exchange's message and the statistics' reduction alone (waiting for the other ranks
    /// included): what overlapping them with the interior's work could hide at most.
    pub messages_s: f64,
}

/// What a coupled window changes on a rank, for an implicit scheme's repetition of it.
struct Snapshot<const D: usize> {
    decomp: Decomposition<D>,
    inner: CpuFluid<D>,
    steps_since_balance: u32,
    last: StepStats,
    wall_ids: Vec<u32>,
}

/// How [`RankFluid::build`] makes the rank's backend.
struct Build<'a, const D: usize> {
    /// The last wall particles that move.
    n_structure: usize,
    /// Their state at the start (a run from the start).
    motion: Option<&'a StructureMotion<D>>,
    /// Their mass scales (empty: all 1).
    scale: &'a [Real],
    /// A checkpoint's state, with its evaluation.
    restore: bool,
}

impl<const D: usize, C: Comm> RankFluid<D, C> {
    /// Rank `comm.rank()` of a run of the fluid particles at rest at `fluid` and the fixed walls at
    /// `walls` (every rank is given all of them, as every rank reads the case), the neighbour grid
    /// covering `domain`; the cuts are recomputed every `rebalance_every` steps (0: never). The first
    /// evaluation is done here.
    pub fn new(
        comm: C,
        params: FluidParams<D>,
        fluid: Vec<Vect<D>>,
        walls: Vec<Vect<D>>,
        domain: Aabb<D>,
        rebalance_every: u32,
    ) -> Result<Self, RankError> {
        let all = FluidState::at_rest(fluid, params.rho0);
        Self::from_state(comm, params, all, walls, domain, rebalance_every)
    }

    /// As [`RankFluid::new`] from every particle's state `all` (ids `0..n`, in any order), evaluated
    /// afresh.
    pub fn from_state(
        comm: C,
        params: FluidParams<D>,
        all: FluidState<D>,
        walls: Vec<Vect<D>>,
        domain: Aabb<D>,
        rebalance_every: u32,
    ) -> Result<Self, RankError> {
        let motion = StructureMotion::default();
        Self::with_structure(
            comm,
            params,
            all,
            walls,
            (&motion, &[]),
            domain,
            rebalance_every,
        )
    }

    /// As [`RankFluid::from_state`] with moving walls (the structure) after the fixed walls, at
    /// `motion.0` (their state at the start; every rank holds all of them), their mass scales
    /// `motion.1` (each particle's `V / dx^d`, as `CpuFluid::with_structure`; empty: all 1).
    pub fn with_structure(
        comm: C,
        params: FluidParams<D>,
        all: FluidState<D>,
        walls: Vec<Vect<D>>,
        (motion, scale): (&StructureMotion<D>, &[Real]),
        domain: Aabb<D>,
        rebalance_every: u32,
    ) -> Result<Self, RankError> {
        let mut walls = crate::cpu::in_cell_order(&params, walls, &domain);
        let start = walls.len();
        walls.extend_from_slice(&motion.pos);
        let mut ws = WallState::fixed(walls, params.rho0);
        ws.vel[start..].copy_from_slice(&motion.vel);
        ws.acc[start..].copy_from_slice(&motion.acc);
        ws.vel_visc[start..].copy_from_slice(&motion.vel);
        let build = Build {
            n_structure: motion.len(),
            motion: Some(motion),
            scale,
            restore: false,
        };
        Self::build(comm, params, all, ws, domain, rebalance_every, build)
    }

    /// Resumes from a checkpoint's state (every particle in id order, the walls as saved, the last
    /// `n_structure` of them moving walls, each with the evaluation it was saved with: the next
    /// step's kick needs the accelerations of the half-step velocities, which an evaluation of the
    /// saved state would not give). Neither the rank count nor the cuts are part of the state, so the
    /// run goes on with the bits of the run that saved it on any number of ranks. `scale`: the
    /// moving walls' mass scales (as [`RankFluid::with_structure`]).
    #[allow(clippy::too_many_arguments)]
    pub fn restore(
        comm: C,
        params: FluidParams<D>,
        all: FluidState<D>,
        walls: WallState<D>,
        (n_structure, scale): (usize, &[Real]),
        domain: Aabb<D>,
        rebalance_every: u32,
    ) -> Result<Self, RankError> {
        let build = Build {
            n_structure,
            motion: None,
            scale,
            restore: true,
        };
        Self::build(comm, params, all, walls, domain, rebalance_every, build)
    }

    fn build(
        comm: C,
        params: FluidParams<D>,
        all: FluidState<D>,
        walls: WallState<D>,
        domain: Aabb<D>,
        rebalance_every: u32,
        how: Build<'_, D>,
    ) -> Result<Self, RankError> {
        check_supported(&params)?;
        let n_structure = how.n_structure;
        let n_fixed = walls.len() - n_structure;
        let decomp = Decomposition::new(&all.pos, None, comm.size())?;
        let halo = halo_supports(&params, n_structure > 0) * params.kernel.support();
        let total = all.len();
        let local = local_part(&all, &decomp, comm.rank(), halo);
        let grid = CellGrid::with_reach(
            domain.min,
            domain.max,
            params.kernel.support(),
            crate::cpu::GRID_REACH,
        );
        let local = in_rank_order(local, &grid);
        let mut wall_ids = near_walls(&walls.pos[..n_fixed], &decomp, comm.rank(), halo, &params);
        wall_ids.extend(n_fixed as u32..walls.len() as u32);
        let mut local_walls = wall_subset(&walls, &wall_ids);
        let structure_scale = if how.scale.iter().all(|&s| s == 1.0) {
            Vec::new()
        } else {
            how.scale.to_vec()
        };
        local_walls.mass_scale =
            crate::cpu::structure_scale(wall_ids.len() - n_structure, n_structure, how.scale);
        // The exchange puts the particles in order before every step; the backend's own reorder,
        // whose phase would then matter, is off.
        let params = FluidParams {
            reorder_every: u32::MAX,
            ..params
        };
        let inner = match (how.restore, how.motion) {
            (true, _) if n_structure > 0 => CpuFluid::restore_with_structure(
                params,
                local,
                local_walls,
                n_structure,
                &structure_scale,
                0,
                domain,
            ),
            (true, _) => CpuFluid::restore(params, local, local_walls, 0, domain),
            (false, Some(m)) if n_structure > 0 => {
                CpuFluid::from_state_with_structure(params, local, local_walls, m, domain)
            }
            (false, _) => CpuFluid::from_state(params, local, local_walls, domain),
        };
        let mut wall_pos = walls.pos;
        wall_pos.truncate(n_fixed);
        let mut me = Self {
            comm,
            decomp,
            inner,
            total,
            halo,
            rebalance_every,
            steps_since_balance: 0,
            last: StepStats::default(),
            wall_pos,
            wall_ids,
            domain,
            n_structure,
            structure_scale,
            snapshot: None,
            timing: RankTiming::default(),
        };
        me.last = me.reduce_stats()?;
        Ok(me)
    }

    /// The ranks' communicator.
    pub(super) fn comm_mut(&mut self) -> &mut C {
        &mut self.comm
    }

    /// This rank.
    pub fn rank(&self) -> usize {
        self.comm.rank()
    }

    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.comm.size()
    }

    /// Fluid particles over all ranks.
    pub fn total(&self) -> usize {
        self.total
    }

    /// The particles this rank holds: its own and its halo.
    pub fn local_count(&self) -> usize {
        self.inner.fluid.len()
    }

    /// The wall particles this rank holds (those near its part).
    pub fn local_walls(&self) -> usize {
        self.inner.walls.len()
    }

    /// The particles this rank owns now.
    pub fn own_count(&self) -> usize {
        let me = self.rank();
        let d = &self.decomp;
        self.inner
            .fluid
            .pos
            .iter()
            .filter(|x| d.owner(x) == me)
            .count()
    }

    /// The parameters.
    pub fn params(&self) -> &FluidParams<D> {
        self.inner.params()
    }

    /// The largest speed and acceleration over all ranks, of the current state.
    pub fn stats(&self) -> StepStats {
        self.last
    }

    /// Sets the gravity from the next step on (every rank must set the same).
    pub fn set_gravity(&mut self, g: Vect<D>) {
        use crate::backend::FluidBackend as _;
        self.inner.set_gravity(g);
    }

    /// One step of `dt` seconds (every rank the same `dt`); the returned statistics are global.
    pub fn step(&mut self, dt: Real) -> Result<StepStats, RankError> {
        self.step_with(dt, None)
    }

    /// The moving walls' number.
    pub fn structure_count(&self) -> usize {
        self.n_structure
    }

    /// The moving walls' state at the start of a window (every rank the same; see
    /// `crate::backend::MovingWalls`).
    pub fn begin_structure_window(&mut self, base: &StructureMotion<D>) {
        self.inner.begin_structure_window(base);
    }

    /// A step of `dt` with the moving walls placed `tau` into the window.
    pub fn step_coupled(&mut self, dt: Real, tau: Real) -> Result<StepStats, RankError> {
        self.step_with(dt, Some(tau))
    }

    fn step_with(&mut self, dt: Real, tau: Option<Real>) -> Result<StepStats, RankError> {
        let t0 = std::time::Instant::now();
        let r = self.step_timed(dt, tau);
        self.timing.steps_s += t0.elapsed().as_secs_f64();
        r
    }

    fn step_timed(&mut self, dt: Real, tau: Option<Real>) -> Result<StepStats, RankError> {
        let limit = MAX_MOVE * self.inner.params.kernel.support();
        let moved = (self.last.u_max + 0.5 * dt * self.last.a_max) * dt;
        if moved.is_nan() || moved > limit {
            return Err(RankError::TooFast { moved, limit });
        }
        self.steps_since_balance += 1;
        if self.rebalance_every > 0 && self.steps_since_balance >= self.rebalance_every {
            self.rebalance()?;
            self.steps_since_balance = 0;
        } else {
            self.exchange()?;
        }
        match tau {
            None => {
                self.inner.step_moving(dt, None);
            }
            Some(tau) => {
                self.inner.step_coupled(dt, tau);
            }
        }
        self.last = self.reduce_stats()?;
        Ok(self.last)
    }

    /// Writes this rank's piece of the particle output `stem` (`<stem>_r<rank>.vtu`): the particles
    /// it owns and the wall particles its part holds, with their global ids. Every rank must call it;
    /// each learns whether all succeeded.
    pub fn write_piece(&mut self, stem: &std::path::Path) -> Result<(), RankError> {
        let me = self.rank();
        let name = stem
            .file_name()
            .map(|n| crate::output::piece_name(&n.to_string_lossy(), me))
            .unwrap_or_default();
        let path = stem.with_file_name(name);
        let (f, w, d) = (&self.inner.fluid, &self.inner.walls, &self.decomp);
        let written = crate::output::write_piece(
            &path,
            f,
            (0..f.len()).filter(|&i| d.owner(&f.pos[i]) == me),
            w,
            (0..w.len())
                .filter(|&k| d.owner(&w.pos[k]) == me)
                .map(|k| (k, self.wall_ids[k])),
        );
        // the lowest rank that failed, or `ranks` for none
        let mut first = [-(if written.is_err() { me } else { self.ranks() } as f64)];
        self.comm.all_reduce_max(&mut first)?;
        let first = (-first[0]) as usize;
        match written {
            Err(source) => Err(RankError::Piece {
                rank: me,
                path,
                source,
            }),
            Ok(()) if first < self.ranks() => Err(RankError::PieceElsewhere(first)),
            Ok(()) => Ok(()),
        }
    }

    /// Keeps this rank's state at a coupled window's start, for [`RankFluid::restore_snapshot`]
    /// (every rank keeps its own; each must do both).
    pub fn save_snapshot(&mut self) {
        match &mut self.snapshot {
            // into the last window's copy, reusing its buffers
            Some(b) => {
                b.decomp.clone_from(&self.decomp);
                b.inner.clone_from(&self.inner);
                b.steps_since_balance = self.steps_since_balance;
                b.last = self.last;
                b.wall_ids.clone_from(&self.wall_ids);
            }
            None => {
                self.snapshot = Some(Box::new(Snapshot {
                    decomp: self.decomp.clone(),
                    inner: self.inner.clone(),
                    steps_since_balance: self.steps_since_balance,
                    last: self.last,
                    wall_ids: self.wall_ids.clone(),
                }))
            }
        }
    }

    /// Back to the state [`RankFluid::save_snapshot`] kept (a repeated iteration of an implicit
    /// scheme starts where the first did, bit for bit); `false` if none was kept.
    pub fn restore_snapshot(&mut self) -> bool {
        let Some(s) = &self.snapshot else {
            return false;
        };
        self.decomp = s.decomp.clone();
        self.inner.clone_from(&s.inner);
        self.steps_since_balance = s.steps_since_balance;
        self.last = s.last;
        self.wall_ids.clone_from(&s.wall_ids);
        true
    }

    /// The fluid's force on each moving wall particle from the last evaluation (each from the rank
    /// whose part holds it), on `root`; `None` on the others. Every rank must call it.
    pub fn structure_forces(&mut self, root: usize) -> Result<Option<Vec<Vect<D>>>, RankError> {
        let me = self.rank();
        let mut all = Vec::new();
        self.inner.structure_forces(&mut all);
        let start = self.inner.walls.len() - self.n_structure;
        let mut mine = Vec::new();
        for (k, f) in all.iter().enumerate() {
            if self.decomp.owner(&self.inner.walls.pos[start + k]) == me {
                mine.extend_from_slice(&(k as u32).to_le_bytes());
                put_reals(&mut mine, f.as_slice());
            }
        }
        let send = (0..self.ranks())
            .map(|r| if r == root { mine.clone() } else { Vec::new() })
            .collect();
        let got = self.comm.all_to_all(send)?;
        if me != root {
            return Ok(None);
        }
        let mut out = vec![Vect::<D>::zeros(); self.n_structure];
        read_indexed(&got, &mut out)?;
        Ok(Some(out))
    }

    /// Sends this rank's particles to the ranks whose halo they lie in and takes the others' in place
    /// of the old halo.
    fn exchange(&mut self) -> Result<(), RankError> {
        let t0 = std::time::Instant::now();
        let local = self.moved(None)?;
        self.inner.fluid = local;
        self.timing.exchange_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Where this rank's steps' time went so far.
    pub fn timing(&self) -> RankTiming {
        self.timing
    }

    /// This rank's particles and halo after an exchange: each rank's own particles (under the
    /// current cuts) go to the ranks that hold them under `new` cuts (the current ones without),
    /// as their own or in their halo.
    fn moved(&mut self, new: Option<&Decomposition<D>>) -> Result<FluidState<D>, RankError> {
        let me = self.rank();
        let ranks = self.ranks();
        let (old, halo) = (&self.decomp, self.halo);
        let to = new.unwrap_or(old);
        let f = &self.inner.fluid;
        let own: Vec<u32> = (0..f.len() as u32)
            .into_par_iter()
            .filter(|&i| old.owner(&f.pos[i as usize]) == me)
            .collect();
        // each rank's records, gathered by chunk in parallel (the order within a buffer does not
        // matter: the receiver sorts), and which own particles this rank keeps
        let (send, keep) = own
            .par_chunks(4096)
            .map(|chunk| {
                let mut bufs = vec![Vec::new(); ranks];
                let mut keep = Vec::new();
                for &i in chunk {
                    let x = &f.pos[i as usize];
                    let mut push = |r: usize| {
                        if r == me {
                            keep.push(i);
                        } else {
                            put_particle(&mut bufs[r], f, i as usize);
                        }
                    };
                    push(to.owner(x));
                    if ranks > 1 {
                        to.halo_ranks(x, halo, &mut push);
                    }
                }
                (bufs, keep)
            })
            .reduce(
                || (vec![Vec::new(); ranks], Vec::new()),
                |(mut a, mut ka), (b, kb)| {
                    for (x, y) in a.iter_mut().zip(b) {
                        x.extend_from_slice(&y);
                    }
                    ka.extend_from_slice(&kb);
                    (a, ka)
                },
            );
        let mut local = std::mem::take(&mut self.inner.fluid);
        local.permute(&keep);
        let t0 = std::time::Instant::now();
        let got = self.comm.all_to_all(send)?;
        self.timing.messages_s += t0.elapsed().as_secs_f64();
        for (r, buf) in got.iter().enumerate() {
            if r != me {
                read_particles(&mut local, buf, r)?;
            }
        }
        Ok(in_rank_order(local, &self.inner.fluid_grid))
    }

    /// New cuts from every particle's position (each rank gets them all, in id order), each rank's
    /// particles and halo moved to the ranks that hold them under the new cuts, and each rank's
    /// backend rebuilt around its new particles and the walls near its new part.
    fn rebalance(&mut self) -> Result<(), RankError> {
        let pos = self.all_positions()?;
        let new = Decomposition::new(&pos, None, self.ranks())?;
        drop(pos);
        let local = self.moved(Some(&new))?;
        self.decomp = new;
        // the walls near the new part: a new backend around them (the next step evaluates afresh
        // after its drift; nothing before it reads the walls)
        let params = self.inner.params().clone();
        self.wall_ids = near_walls(
            &self.wall_pos,
            &self.decomp,
            self.rank(),
            self.halo,
            &params,
        );
        let n_fixed = self.wall_pos.len() as u32;
        self.wall_ids
            .extend(n_fixed..n_fixed + self.n_structure as u32);
        let old = &self.inner.walls;
        let start = old.len() - self.n_structure;
        let pos: Vec<Vect<D>> = self
            .wall_ids
            .iter()
            .map(|&k| match k.checked_sub(n_fixed) {
                None => self.wall_pos[k as usize],
                Some(j) => old.pos[start + j as usize],
            })
            .collect();
        let mut walls = WallState::fixed(pos, params.rho0);
        let s = walls.len() - self.n_structure;
        walls.vel[s..].copy_from_slice(&old.vel[start..]);
        walls.acc[s..].copy_from_slice(&old.acc[start..]);
        walls.vel_visc[s..].copy_from_slice(&old.vel_visc[start..]);
        let base = self.inner.structure_base.clone();
        self.inner = if self.n_structure > 0 {
            CpuFluid::restore_with_structure(
                params,
                local,
                walls,
                self.n_structure,
                &self.structure_scale,
                0,
                self.domain,
            )
        } else {
            CpuFluid::restore(params, local, walls, 0, self.domain)
        };
        self.inner.structure_base = base;
        Ok(())
    }

    /// Every particle's position in id order, on every rank (4 d bytes a particle: the new cuts
    /// need them all).
    fn all_positions(&mut self) -> Result<Vec<Vect<D>>, RankError> {
        let me = self.rank();
        let f = &self.inner.fluid;
        let mut mine = Vec::new();
        for (i, x) in f.pos.iter().enumerate() {
            if self.decomp.owner(x) == me {
                mine.extend_from_slice(&f.id[i].to_le_bytes());
                put_reals(&mut mine, x.as_slice());
            }
        }
        let got = self.comm.all_to_all(vec![mine; self.ranks()])?;
        let mut pos = vec![Vect::<D>::from_element(Real::NAN); self.total];
        let seen = read_indexed(&got, &mut pos)?;
        if seen != self.total {
            return Err(RankError::Lost {
                found: seen,
                total: self.total,
            });
        }
        Ok(pos)
    }

    /// Every rank's particles (in id order) and the walls (each wall particle's state from the rank
    /// whose part holds it), on `root`; `None` on the other ranks. Every rank must call it. For
    /// outputs and checkpoints.
    pub fn gather(
        &mut self,
        root: usize,
    ) -> Result<Option<(FluidState<D>, WallState<D>)>, RankError> {
        self.gather_where(root, |_, _| true, |_| true)
    }

    /// What `probes` read at time `t` ([`Footprint`]), on `root`: the fluid particles they read (in
    /// id order), and every wall particle at its position, with the state of those they read (the
    /// others at rest). Probes sampled from it have the bits of probes sampled from [`RankFluid::gather`].
    /// Every rank must call it.
    pub fn gather_for_probes(
        &mut self,
        probes: &[Probe<D>],
        t: f64,
        root: usize,
    ) -> Result<Option<(FluidState<D>, WallState<D>)>, RankError> {
        let me = self.rank();
        let w = &self.inner.walls;
        let moving = &w.pos[w.len() - self.n_structure..];
        let fp = Footprint::of(probes, t, (&self.wall_pos, moving), self.inner.params());
        let f = &self.inner.fluid;
        let d = &self.decomp;
        // each front probe's particle on this rank (the furthest along the axis of those it owns)
        let mut picks: Vec<usize> = fp
            .fronts
            .iter()
            .filter_map(|&(axis, min)| {
                // NaN positions skipped, as the probe's maximum skips them
                (0..f.len())
                    .filter(|&i| {
                        f.neighbours[i] >= min
                            && !f.pos[i][axis].is_nan()
                            && d.owner(&f.pos[i]) == me
                    })
                    .max_by(|&a, &b| f.pos[a][axis].total_cmp(&f.pos[b][axis]))
            })
            .collect();
        picks.sort_unstable();
        self.gather_where(
            root,
            |f, i| fp.reads_fluid(&f.pos[i]) || picks.binary_search(&i).is_ok(),
            |x| fp.reads_wall(x),
        )
    }

    /// Every wall particle's position: the fixed walls, then the moving ones (which every rank holds).
    fn all_wall_positions(&self) -> Vec<Vect<D>> {
        let w = &self.inner.walls;
        let mut pos = self.wall_pos.clone();
        pos.extend_from_slice(&w.pos[w.len() - self.n_structure..]);
        pos
    }

    /// The fluid particles `i` with `fluid(local fluid, i)` and the wall particles at `x` with
    /// `wall(x)` of every rank, each from the rank that owns it, on `root`: the fluid in id order,
    /// every wall particle at its position with the state of those chosen. `None` on the other ranks.
    fn gather_where(
        &mut self,
        root: usize,
        fluid: impl Fn(&FluidState<D>, usize) -> bool,
        wall: impl Fn(&Vect<D>) -> bool,
    ) -> Result<Option<(FluidState<D>, WallState<D>)>, RankError> {
        let me = self.rank();
        let ranks = self.ranks();
        let (f, w, d) = (&self.inner.fluid, &self.inner.walls, &self.decomp);
        let mut mine = Vec::new();
        for i in 0..f.len() {
            if d.owner(&f.pos[i]) == me && fluid(f, i) {
                put_particle(&mut mine, f, i);
            }
        }
        let mut mine_w = Vec::new();
        for k in 0..w.len() {
            if d.owner(&w.pos[k]) == me && wall(&w.pos[k]) {
                put_wall(&mut mine_w, w, k, self.wall_ids[k]);
            }
        }
        let to_root = |b: Vec<u8>| {
            let mut send = vec![Vec::new(); ranks];
            send[root] = b;
            send
        };
        let got = self.comm.all_to_all(to_root(mine))?;
        let got_w = self.comm.all_to_all(to_root(mine_w))?;
        if me != root {
            return Ok(None);
        }
        let mut all = FluidState::default();
        for (r, buf) in got.iter().enumerate() {
            read_particles(&mut all, buf, r)?;
        }
        let mut order: Vec<u32> = (0..all.len() as u32).collect();
        order.sort_unstable_by_key(|&k| all.id[k as usize]);
        all.permute(&order);
        // the fixed walls, then the moving ones as every rank holds them, then each wall's state
        // from the rank whose part holds it
        let w = &self.inner.walls;
        let start = w.len() - self.n_structure;
        let mut walls = WallState::fixed(self.all_wall_positions(), self.inner.params.rho0);
        let s = walls.len() - self.n_structure;
        walls.vel[s..].copy_from_slice(&w.vel[start..]);
        walls.acc[s..].copy_from_slice(&w.acc[start..]);
        walls.mass_scale = crate::cpu::structure_scale(s, self.n_structure, &self.structure_scale);
        for (r, buf) in got_w.iter().enumerate() {
            read_walls(&mut walls, buf, r)?;
        }
        Ok(Some((all, walls)))
    }

    /// The global statistics of the local state: the largest over each rank's own particles, reduced.
    fn reduce_stats(&mut self) -> Result<StepStats, RankError> {
        let me = self.rank();
        let d = &self.decomp;
        let f = &self.inner.fluid;
        let (u2, a2) = (0..f.len())
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| d.owner(&f.pos[i]) == me)
            .map(|i| {
                (
                    f.vel[i].norm_squared() as f64,
                    f.acc[i].norm_squared() as f64,
                )
            })
            .reduce(|| (0.0, 0.0), |x, y| (nan_max(x.0, y.0), nan_max(x.1, y.1)));
        let mut m = [u2, a2];
        let t0 = std::time::Instant::now();
        self.comm.all_reduce_max(&mut m)?;
        self.timing.messages_s += t0.elapsed().as_secs_f64();
        Ok(StepStats {
            u_max: (m[0] as Real).sqrt(),
            a_max: (m[1] as Real).sqrt(),
        })
    }
}

/// `max` that propagates NaN.
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The particles of `all` that rank `me` holds: those its part holds and those within `halo` of it.
fn local_part<const D: usize>(
    all: &FluidState<D>,
    decomp: &Decomposition<D>,
    me: usize,
    halo: Real,
) -> FluidState<D> {
    let mut local = FluidState::default();
    for (i, x) in all.pos.iter().enumerate() {
        let mut near = decomp.owner(x) == me;
        decomp.halo_ranks(x, halo, |r| near |= r == me);
        if near {
            push_particle(&mut local, all, i);
        }
    }
    local
}

/// The wall particles rank `me` needs: those within the halo and one support more of its part (the
/// walls near any particle whose values it must get right, and their wall neighbours), by global
/// index.
fn near_walls<const D: usize>(
    walls: &[Vect<D>],
    decomp: &Decomposition<D>,
    me: usize,
    halo: Real,
    params: &FluidParams<D>,
) -> Vec<u32> {
    let reach = halo + params.kernel.support();
    (0..walls.len() as u32)
        .into_par_iter()
        .filter(|&k| {
            let x = &walls[k as usize];
            let mut near = decomp.owner(x) == me;
            decomp.halo_ranks(x, reach, |r| near |= r == me);
            near
        })
        .collect()
}

/// The wall particles `ids` of `w`, in that order.
fn wall_subset<const D: usize>(w: &WallState<D>, ids: &[u32]) -> WallState<D> {
    WallState {
        pos: ids.iter().map(|&k| w.pos[k as usize]).collect(),
        vel: ids.iter().map(|&k| w.vel[k as usize]).collect(),
        acc: ids.iter().map(|&k| w.acc[k as usize]).collect(),
        rho: ids.iter().map(|&k| w.rho[k as usize]).collect(),
        drho: ids.iter().map(|&k| w.drho[k as usize]).collect(),
        p: ids.iter().map(|&k| w.p[k as usize]).collect(),
        wall_sum: ids.iter().map(|&k| w.wall_sum[k as usize]).collect(),
        vel_visc: ids.iter().map(|&k| w.vel_visc[k as usize]).collect(),
        mass_scale: None,
    }
}

/// `s` in cell order and, within a cell, by id (the order that makes the sums independent of the
/// rank count).
fn in_rank_order<const D: usize>(mut s: FluidState<D>, grid: &CellGrid<D>) -> FluidState<D> {
    let keys: Vec<u64> = s
        .pos
        .par_iter()
        .zip(s.id.par_iter())
        .with_min_len(4096)
        .map(|(x, &id)| ((grid.cell_index(x) as u64) << 32) | id as u64)
        .collect();
    let mut order: Vec<u32> = (0..s.len() as u32).collect();
    order.par_sort_unstable_by_key(|&k| keys[k as usize]);
    s.permute(&order);
    s
}

/// Bytes of one particle's record: position, velocity and acceleration, density, density rate,
/// pressure, id and neighbour count.
const fn particle_bytes(d: usize) -> usize {
    4 * (3 * d + 5)
}

fn put_reals(buf: &mut Vec<u8>, v: &[Real]) {
    for x in v {
        buf.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_particle<const D: usize>(buf: &mut Vec<u8>, f: &FluidState<D>, i: usize) {
    put_reals(buf, f.pos[i].as_slice());
    put_reals(buf, f.vel[i].as_slice());
    put_reals(buf, f.acc[i].as_slice());
    put_reals(buf, &[f.rho[i], f.drho[i], f.p[i]]);
    buf.extend_from_slice(&f.id[i].to_le_bytes());
    buf.extend_from_slice(&f.neighbours[i].to_le_bytes());
}

fn push_particle<const D: usize>(to: &mut FluidState<D>, f: &FluidState<D>, i: usize) {
    to.pos.push(f.pos[i]);
    to.vel.push(f.vel[i]);
    to.acc.push(f.acc[i]);
    to.rho.push(f.rho[i]);
    to.drho.push(f.drho[i]);
    to.p.push(f.p[i]);
    to.id.push(f.id[i]);
    to.neighbours.push(f.neighbours[i]);
}

/// Reads 4-byte little-endian words from a record.
struct Words<'a>(std::slice::ChunksExact<'a, u8>);

impl Words<'_> {
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.0.next().expect("whole records").try_into().unwrap())
    }

    fn real(&mut self) -> Real {
        Real::from_bits(self.u32())
    }

    fn vect<const D: usize>(&mut self) -> Vect<D> {
        Vect::<D>::from_fn(|_, _| self.real())
    }
}

/// Appends the particles of `buf`, from rank `rank`, to `to`.
fn read_particles<const D: usize>(
    to: &mut FluidState<D>,
    buf: &[u8],
    rank: usize,
) -> Result<(), RankError> {
    records(buf, rank, particle_bytes(D), |w| {
        to.pos.push(w.vect());
        to.vel.push(w.vect());
        to.acc.push(w.vect());
        to.rho.push(w.real());
        to.drho.push(w.real());
        to.p.push(w.real());
        to.id.push(w.u32());
        to.neighbours.push(w.u32());
        true
    })
}

/// Calls `read` with the words of each `record`-byte record of `buf`, from rank `rank`: a buffer
/// that is not a whole number of records, or a record `read` refuses (`false`: an index out of
/// range), is corrupt.
fn records(
    buf: &[u8],
    rank: usize,
    record: usize,
    mut read: impl FnMut(&mut Words<'_>) -> bool,
) -> Result<(), RankError> {
    let corrupt = RankError::Corrupt {
        rank,
        len: buf.len(),
        record,
    };
    if buf.len() % record != 0 {
        return Err(corrupt);
    }
    for rec in buf.chunks_exact(record) {
        if !read(&mut Words(rec.chunks_exact(4))) {
            return Err(corrupt);
        }
    }
    Ok(())
}

/// Writes the `(index, vector)` records of each rank's buffer in `got` into `out` at their indices;
/// returns how many there were.
fn read_indexed<const D: usize>(got: &[Vec<u8>], out: &mut [Vect<D>]) -> Result<usize, RankError> {
    let mut n = 0;
    for (rank, buf) in got.iter().enumerate() {
        records(buf, rank, 4 * (1 + D), |w| {
            let Some(x) = out.get_mut(w.u32() as usize) else {
                return false;
            };
            *x = w.vect();
            n += 1;
            true
        })?;
    }
    Ok(n)
}

/// Bytes of one wall particle's record: index, density, density rate, pressure, viscous velocity.
const fn wall_bytes(d: usize) -> usize {
    4 * (4 + d)
}

/// Wall particle `k` of this rank, global index `id`.
fn put_wall<const D: usize>(buf: &mut Vec<u8>, w: &WallState<D>, k: usize, id: u32) {
    buf.extend_from_slice(&id.to_le_bytes());
    put_reals(buf, &[w.rho[k], w.drho[k], w.p[k]]);
    put_reals(buf, w.vel_visc[k].as_slice());
}

/// Writes the wall states of `buf`, from rank `rank`, into `walls`.
fn read_walls<const D: usize>(
    walls: &mut WallState<D>,
    buf: &[u8],
    rank: usize,
) -> Result<(), RankError> {
    records(buf, rank, wall_bytes(D), |w| {
        let k = w.u32() as usize;
        if k >= walls.len() {
            return false;
        }
        walls.rho[k] = w.real();
        walls.drho[k] = w.real();
        walls.p[k] = w.real();
        walls.vel_visc[k] = w.vect();
        true
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ranks::SingleRank;
    use sph_core::lattice::fill_box;

    fn block() -> (FluidParams<2>, Vec<Vect<2>>, Aabb<2>) {
        let p = crate::physics::params::testing::params_2d();
        let bx = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.05, 0.05));
        let pts = fill_box(&bx, p.dx);
        (p, pts, bx.grown(0.05))
    }

    /// Options the exchange cannot carry yet are refused by their case key, before any step.
    #[test]
    fn unsupported_options_are_refused_by_key() {
        let (p, pts, domain) = block();
        for (p, key) in [
            (
                FluidParams {
                    density: DensityMethod::Continuity,
                    ..p.clone()
                },
                "fluid.numerics.density",
            ),
            (
                FluidParams {
                    shifting: Shifting::DeltaPlus,
                    ..p.clone()
                },
                "fluid.numerics.shifting",
            ),
        ] {
            let e = RankFluid::new(SingleRank, p, pts.clone(), Vec::new(), domain, 0)
                .err()
                .expect("refused");
            let msg = e.to_string();
            assert!(
                msg.contains(key) && msg.contains("not supported on ranks"),
                "{msg}"
            );
        }
    }

    /// More ranks than particles: a clear error from the decomposition, not a panic.
    #[test]
    fn more_ranks_than_particles_is_an_error() {
        let (p, pts, domain) = block();
        let comm = crate::ranks::threads::ThreadComm::group(3).remove(0);
        let e = RankFluid::new(comm, p, pts[..2].to_vec(), Vec::new(), domain, 0)
            .err()
            .expect("refused");
        assert!(matches!(e, RankError::Decomp(_)), "{e}");
        assert!(e.to_string().contains("cannot be split"), "{e}");
    }

    /// One rank alone holds every particle and no halo, and a step moves them.
    #[test]
    fn one_rank_holds_everything() {
        let (p, pts, domain) = block();
        let n = pts.len();
        let mut f = RankFluid::new(SingleRank, p, pts, Vec::new(), domain, 0).unwrap();
        assert_eq!((f.local_count(), f.own_count(), f.total()), (n, n, n));
        f.step(1e-5).unwrap();
        let (fs, _) = f.gather(0).unwrap().unwrap();
        assert_eq!(fs.len(), n);
        assert!(
            fs.vel.iter().any(|v| v.norm() > 0.0),
            "gravity moved nothing"
        );
    }
}
