//! The CPU backend: rayon over particles, cell lists by counting sort, particles reordered by cell every
//! `reorder_every` steps. Every per-particle sum is a gather (each particle sums over its neighbours and
//! writes only itself), so the loops need no atomics and give the same result on any thread count.
//!
//! One evaluation, in order: cell lists ([`CpuFluid::evaluate`]), density ([`density`]), fluid pressure
//! by the EOS, wall density/pressure ([`walls`]), accelerations and density rates ([`forces`]).

mod density;
mod forces;
mod integrate;
mod walls;

use rayon::prelude::*;
use sph_core::grid::{permute, CellGrid};
use sph_core::lattice::Aabb;
use sph_core::{Real, Vect};

use crate::backend::{FluidBackend, StepStats};
use crate::case::DensityMethod;
use crate::physics::eos::Tait;
use crate::physics::params::FluidParams;
use crate::state::{FluidState, WallState};

/// Cells per kernel support in the neighbour grid (2: fewer rejected candidates than 1, measured
/// faster on the 2D dam break; see `docs/benchmarks.md`).
const GRID_REACH: usize = 2;

/// The CPU fluid solver.
pub struct CpuFluid<const D: usize> {
    pub(crate) params: FluidParams<D>,
    pub(crate) eos: Tait,
    pub(crate) fluid: FluidState<D>,
    pub(crate) walls: WallState<D>,
    pub(crate) fluid_grid: CellGrid<D>,
    pub(crate) wall_grid: CellGrid<D>,
    /// `1 / rho` of each fluid particle (scratch of the force pass, saves divisions per pair).
    pub(crate) inv_rho: Vec<Real>,
    steps_since_reorder: u32,
}

impl<const D: usize> CpuFluid<D> {
    /// A solver for fluid particles at rest at `fluid` and fixed walls at `walls`, the neighbour grid
    /// covering `domain`; the first evaluation (accelerations at t = 0) is done here.
    pub fn new(params: FluidParams<D>, fluid: Vec<Vect<D>>, walls: Vec<Vect<D>>, domain: Aabb<D>) -> Self {
        let eos = Tait::new(params.rho0, params.c0, params.gamma);
        let cell = params.kernel.support();
        let mut wall_grid = CellGrid::with_reach(domain.min, domain.max, cell, GRID_REACH);
        wall_grid.build(&walls);
        let mut walls = WallState::fixed(walls, params.rho0);
        // Walls are in cell order from here on, so their neighbour loops read memory in order.
        let order = wall_grid.sorted().to_vec();
        permute(&mut walls.pos, &order);
        wall_grid.build(&walls.pos);
        let mut s = Self {
            fluid_grid: CellGrid::with_reach(domain.min, domain.max, cell, GRID_REACH),
            wall_grid,
            fluid: FluidState::at_rest(fluid, params.rho0),
            walls,
            eos,
            params,
            inv_rho: Vec::new(),
            steps_since_reorder: u32::MAX,
        };
        s.init_wall_sums();
        s.evaluate();
        s
    }

    /// From a full state (restart, or the same state as another backend).
    pub fn from_state(params: FluidParams<D>, fluid: FluidState<D>, walls: WallState<D>, domain: Aabb<D>) -> Self {
        let eos = Tait::new(params.rho0, params.c0, params.gamma);
        let cell = params.kernel.support();
        let mut wall_grid = CellGrid::with_reach(domain.min, domain.max, cell, GRID_REACH);
        wall_grid.build(&walls.pos);
        let mut s = Self {
            fluid_grid: CellGrid::with_reach(domain.min, domain.max, cell, GRID_REACH),
            wall_grid,
            fluid,
            walls,
            eos,
            params,
            inv_rho: Vec::new(),
            steps_since_reorder: u32::MAX,
        };
        s.init_wall_sums();
        s.evaluate();
        s
    }

    /// The parameters.
    pub fn params(&self) -> &FluidParams<D> {
        &self.params
    }

    /// Full evaluation at the current positions and velocities: cell lists, densities, pressures, wall
    /// states, accelerations.
    pub(crate) fn evaluate(&mut self) {
        self.fluid_grid.build(&self.fluid.pos);
        if self.steps_since_reorder >= self.params.reorder_every {
            self.reorder();
            self.steps_since_reorder = 0;
        }
        self.steps_since_reorder = self.steps_since_reorder.saturating_add(1);
        if self.params.density != DensityMethod::Continuity {
            self.summation_density();
        }
        let eos = self.eos;
        self.inv_rho.resize(self.fluid.len(), 0.0);
        self.fluid
            .p
            .par_iter_mut()
            .zip(self.inv_rho.par_iter_mut())
            .zip(self.fluid.rho.par_iter())
            .with_min_len(1024)
            .for_each(|((p, inv), rho)| {
                *p = eos.pressure(*rho);
                *inv = 1.0 / *rho;
            });
        self.update_walls();
        self.compute_forces();
    }

    /// Puts the fluid arrays in cell order (the grid's current sort).
    fn reorder(&mut self) {
        let order = self.fluid_grid.sorted().to_vec();
        let f = &mut self.fluid;
        permute(&mut f.pos, &order);
        permute(&mut f.vel, &order);
        permute(&mut f.acc, &order);
        permute(&mut f.rho, &order);
        permute(&mut f.drho, &order);
        permute(&mut f.p, &order);
        permute(&mut f.id, &order);
        permute(&mut f.neighbours, &order);
        self.fluid_grid.mark_reordered();
    }

    fn max_stats(&self) -> StepStats {
        let (u2, a2) = self
            .fluid
            .vel
            .par_iter()
            .zip(self.fluid.acc.par_iter())
            .with_min_len(4096)
            .map(|(v, a)| (v.norm_squared(), a.norm_squared()))
            .reduce(|| (0.0, 0.0), |x, y| (nan_max(x.0, y.0), nan_max(x.1, y.1)));
        StepStats {
            u_max: u2.sqrt(),
            a_max: a2.sqrt(),
        }
    }
}

/// `max` that propagates NaN (so a blow-up is seen by the loop, not hidden).
fn nan_max(a: Real, b: Real) -> Real {
    if a.is_nan() || b.is_nan() {
        Real::NAN
    } else {
        a.max(b)
    }
}

impl<const D: usize> FluidBackend<D> for CpuFluid<D> {
    fn describe(&self) -> String {
        format!("cpu (rayon, {} threads)", rayon::current_num_threads())
    }

    fn step(&mut self, dt: Real) -> StepStats {
        self.kick(0.5 * dt);
        self.drift(dt);
        self.evaluate();
        self.kick(0.5 * dt);
        self.max_stats()
    }

    fn stats(&self) -> StepStats {
        self.max_stats()
    }

    fn set_gravity(&mut self, g: Vect<D>) {
        self.params.gravity = g;
    }

    fn state(&mut self) -> (&FluidState<D>, &WallState<D>) {
        (&self.fluid, &self.walls)
    }
}
