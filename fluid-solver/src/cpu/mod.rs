//! The CPU backend: rayon over particles, cell lists by counting sort, particles reordered by cell every
//! `reorder_every` steps. Every per-particle sum is a gather (each particle sums over its neighbours and
//! writes only itself), so the loops need no atomics and give the same result on any thread count.
//!
//! One evaluation, in order: cell lists ([`CpuFluid::evaluate`]), density ([`density`]), fluid pressure
//! by the EOS, wall density/pressure ([`walls`]), accelerations and density rates ([`forces`]).

mod continuity;
mod correction;
mod density;
mod forces;
mod integrate;
mod shifting;
mod structure;
mod walls;

pub use crate::state::StructureMotion;

pub(crate) use structure::{near_fixed_walls, needs_wall_sums, structure_grid, structure_scale};

pub(crate) use density::sums_over;
pub(crate) use forces::{wall_pair, PairConsts};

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
pub(crate) const GRID_REACH: usize = 2;

/// The CPU fluid solver. `Clone` is its exact in-memory snapshot (an implicit coupling scheme repeats
/// a window from it).
#[derive(Clone)]
pub struct CpuFluid<const D: usize> {
    pub(crate) params: FluidParams<D>,
    pub(crate) eos: Tait,
    pub(crate) fluid: FluidState<D>,
    pub(crate) walls: WallState<D>,
    pub(crate) fluid_grid: CellGrid<D>,
    /// Cell list of the fixed walls (`walls[..structure_start]`), built once.
    pub(crate) wall_grid: CellGrid<D>,
    /// Cell list of the structure particles (`walls[structure_start..]`, indices from
    /// `structure_start`), rebuilt whenever they move.
    pub(crate) structure_grid: CellGrid<D>,
    /// The fixed walls' part of the fixed walls' wall sums (constant).
    pub(crate) fixed_sums: Vec<Real>,
    /// The fixed walls the structure can reach (see [`structure::near_fixed_walls`]; `None`: all).
    pub(crate) near_walls: Option<Vec<u32>>,
    /// The structure's state at the start of the current coupling window (see
    /// [`crate::backend::CoupledFluid`]).
    pub(crate) structure_base: StructureMotion<D>,
    /// Scratch of [`crate::backend::CoupledFluid::step_coupled`].
    pub(crate) structure_now: StructureMotion<D>,
    /// `1 / rho` of each fluid particle (scratch of the force pass, saves divisions per pair).
    pub(crate) inv_rho: Vec<Real>,
    /// Neighbour lists of the current evaluation, by chunk of particles.
    pub(crate) lists: Vec<density::ChunkLists>,
    /// With `pressure_gradient = "corrected"`: each fluid particle's correction matrix `B_i` of the
    /// current evaluation (empty otherwise).
    pub(crate) corr: Vec<crate::physics::correction::Mat<D>>,
    /// With `shifting = "delta-plus"`: the shift of the coming drift (scratch, see [`shifting`]).
    pub(crate) shift: Vec<Vect<D>>,
    steps_since_reorder: u32,
    /// Index of the first structure (moving wall) particle; `walls.len()` when there are none.
    pub(crate) structure_start: usize,
}

impl<const D: usize> CpuFluid<D> {
    /// A solver for fluid particles at rest at `fluid` and fixed walls at `walls`, the neighbour grid
    /// covering `domain`; the first evaluation (accelerations at t = 0) is done here.
    pub fn new(
        params: FluidParams<D>,
        fluid: Vec<Vect<D>>,
        walls: Vec<Vect<D>>,
        domain: Aabb<D>,
    ) -> Self {
        let walls = in_cell_order(&params, walls, &domain);
        let rho0 = params.rho0;
        Self::from_state(
            params,
            FluidState::at_rest(fluid, rho0),
            WallState::fixed(walls, rho0),
            domain,
        )
    }

    /// From a full state (the same state as another backend, or a test's): evaluated afresh, with the
    /// particles put in cell order first.
    pub fn from_state(
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        domain: Aabb<D>,
    ) -> Self {
        let mut s = Self::with_grids(params, fluid, walls, u32::MAX, domain, 0);
        s.evaluate();
        s
    }

    /// Resumes exactly from a checkpointed state: the arrays as saved (in their saved order) and the
    /// reorder phase; cell and neighbour lists are rebuilt from the saved positions (deterministic), and
    /// nothing is re-evaluated, so the next step is bit-identical to the uninterrupted run's.
    pub fn restore(
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        steps_since_reorder: u32,
        domain: Aabb<D>,
    ) -> Self {
        Self::restore_split(params, fluid, walls, steps_since_reorder, domain, 0)
    }

    /// [`CpuFluid::restore`] with the last `n_structure` wall particles the structure.
    pub(crate) fn restore_split(
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        steps_since_reorder: u32,
        domain: Aabb<D>,
        n_structure: usize,
    ) -> Self {
        let mut s = Self::with_grids(
            params,
            fluid,
            walls,
            steps_since_reorder,
            domain,
            n_structure,
        );
        s.fluid_grid.build(&s.fluid.pos);
        // Summation recomputes the same densities from the same positions; keep the saved ones anyway.
        let rho = s.fluid.rho.clone();
        s.neighbours_and_density(false);
        s.fluid.rho = rho;
        s.inv_rho = s.fluid.rho.iter().map(|r| 1.0 / r).collect();
        // the saved densities (fluid and walls) give the saved run's matrices (structure forces may
        // be asked for before the next evaluation)
        if s.corrected() {
            s.compute_correction();
        }
        s
    }

    /// Whether the pressure gradient is kernel-gradient corrected.
    pub(crate) fn corrected(&self) -> bool {
        self.params.pressure_gradient == crate::case::PressureGradient::Corrected
    }

    /// The solver around a state whose last `n_structure` wall particles are the structure: grids
    /// over `domain`, the fixed walls' and the structure's cell lists and the wall sums built, nothing
    /// evaluated.
    fn with_grids(
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        steps_since_reorder: u32,
        domain: Aabb<D>,
        n_structure: usize,
    ) -> Self {
        let eos = Tait::new(params.rho0, params.c0, params.gamma);
        let cell = params.kernel.support();
        let start = walls.len() - n_structure;
        // each grid with its copy of the positions in cell order, which the density pass reads; the
        // walls' and the structure's with their occupied cells (most fluid particles have none
        // of theirs within reach)
        let mut wall_grid = CellGrid::with_reach(domain.min, domain.max, cell, GRID_REACH)
            .keep_positions()
            .track_occupied();
        wall_grid.build(&walls.pos[..start]);
        let fixed_sums = density::sums_over(
            &params.kernel,
            &wall_grid,
            &walls.pos[..start],
            None,
            &walls.pos[..start],
        );
        let mut s = Self {
            fluid_grid: CellGrid::with_reach(domain.min, domain.max, cell, GRID_REACH)
                .keep_positions(),
            wall_grid,
            structure_grid: structure::structure_grid(&params, &domain)
                .keep_positions()
                .track_occupied(),
            near_walls: structure::near_fixed_walls(&params, &walls.pos[..start]),
            fixed_sums,
            structure_base: StructureMotion::default(),
            structure_now: StructureMotion::default(),
            fluid,
            walls,
            eos,
            params,
            inv_rho: Vec::new(),
            lists: Vec::new(),
            corr: Vec::new(),
            shift: Vec::new(),
            steps_since_reorder,
            structure_start: start,
        };
        s.structure_grid.build(&s.walls.pos[start..]);
        s.init_wall_sums();
        s
    }

    /// Steps since the particles were last put in cell order (part of the exact state).
    pub fn steps_since_reorder(&self) -> u32 {
        self.steps_since_reorder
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
        // densities, then each particle's pressure and 1 / rho, in the same pass
        self.neighbours_and_density(true);
        self.update_walls();
        if self.corrected() {
            self.compute_correction();
        }
        self.compute_forces();
    }

    /// Puts the fluid arrays in cell order (the grid's current sort).
    fn reorder(&mut self) {
        self.fluid.permute(self.fluid_grid.sorted());
        self.fluid_grid.mark_reordered();
    }

    /// One kick-drift-kick step; with `motion`, the structure is moved there after the continuity
    /// density's advance (whose rates are those of the state at the step's start, the structure
    /// included) and before the drift, so the evaluation sees it there (as the GPU backend).
    pub(crate) fn step_moving(
        &mut self,
        dt: Real,
        motion: Option<&StructureMotion<D>>,
    ) -> StepStats {
        let shifting = self.params.shifting == crate::case::Shifting::DeltaPlus;
        if self.params.density != DensityMethod::Continuity && !shifting {
            // Nothing between the kick and the drift reads the fluid's velocities or positions but
            // the structure's move, which touches the walls only: the two in one pass.
            if let Some(m) = motion {
                self.set_structure(m);
            }
            self.kick_drift(0.5 * dt, dt);
            return self.finish_step(dt);
        }
        self.kick(0.5 * dt);
        if self.params.density == DensityMethod::Continuity {
            self.advance_density(dt);
        }
        if shifting {
            // from the last evaluation's lists, before the structure moves
            let u_max = self.max_stats().u_max;
            self.compute_shift(dt, u_max);
        }
        if let Some(m) = motion {
            self.set_structure(m);
        }
        if shifting {
            self.drift_shifted(dt);
        } else {
            self.drift(dt);
        }
        self.finish_step(dt)
    }

    /// The step after the drift: the evaluation and the last kick, with the step's statistics.
    fn finish_step(&mut self, dt: Real) -> StepStats {
        self.evaluate();
        stats_of(self.kick_stats(0.5 * dt))
    }

    pub(crate) fn max_stats(&self) -> StepStats {
        let (u2, a2) = self
            .fluid
            .vel
            .par_iter()
            .zip(self.fluid.acc.par_iter())
            .with_min_len(4096)
            .map(|(v, a)| (v.norm_squared(), a.norm_squared()))
            .reduce(|| (0.0, 0.0), max_pair);
        stats_of((u2, a2))
    }
}

/// Wall positions in cell order (as [`CpuFluid::new`] holds them, so that their neighbour loops read
/// memory in order).
pub(crate) fn in_cell_order<const D: usize>(
    params: &FluidParams<D>,
    mut walls: Vec<Vect<D>>,
    domain: &Aabb<D>,
) -> Vec<Vect<D>> {
    let mut grid =
        CellGrid::with_reach(domain.min, domain.max, params.kernel.support(), GRID_REACH);
    grid.build(&walls);
    permute(&mut walls, grid.sorted());
    walls
}

/// The step's statistics from the largest `|v|^2` and `|a|^2`.
fn stats_of((u2, a2): (Real, Real)) -> StepStats {
    StepStats {
        u_max: u2.sqrt(),
        a_max: a2.sqrt(),
    }
}

/// Component-wise [`nan_max`] of two `(|v|^2, |a|^2)` pairs (the reduction of the step's maxima).
fn max_pair(x: (Real, Real), y: (Real, Real)) -> (Real, Real) {
    (nan_max(x.0, y.0), nan_max(x.1, y.1))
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
        format!(
            "cpu (rayon, {} threads, {})",
            rayon::current_num_threads(),
            sph_core::isa::active()
        )
    }

    fn step(&mut self, dt: Real) -> StepStats {
        self.step_moving(dt, None)
    }

    fn stats(&self) -> StepStats {
        self.max_stats()
    }

    fn set_gravity(&mut self, g: Vect<D>) {
        self.params.gravity = g;
    }

    fn reorder_phase(&self) -> Option<u32> {
        Some(self.steps_since_reorder)
    }

    fn state(&mut self) -> (&FluidState<D>, &WallState<D>) {
        (&self.fluid, &self.walls)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::DensityMethod;
    use sph_core::lattice::fill_box;

    fn params(density: DensityMethod) -> FluidParams<2> {
        FluidParams {
            density,
            ..crate::physics::params::testing::params_2d()
        }
    }

    /// With the lattice-sum mass, summation density is `rho0` at every interior particle of the
    /// initial lattice (conservation of the rest state; f32 round-off).
    #[test]
    fn summation_density_is_rest_density_on_the_lattice() {
        let p = params(DensityMethod::Summation);
        let bx = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.3, 0.3));
        let pts = fill_box(&bx, p.dx);
        let s = CpuFluid::new(p.clone(), pts, Vec::new(), bx.grown(0.05));
        let inner = bx.grown(-3.0 * p.kernel.support());
        let mut n = 0;
        for (x, rho) in s.fluid.pos.iter().zip(&s.fluid.rho) {
            if inner.contains(x, 0.0) {
                assert!((rho / 1000.0 - 1.0).abs() < 2e-5, "rho = {rho}");
                n += 1;
            }
        }
        assert!(n > 50);
    }

    /// Pair forces are antisymmetric, so with no walls and no gravity the total momentum rate
    /// `sum_i m a_i` vanishes to round-off, on a disordered cloud with random velocities and densities
    /// (both density methods, the corrected pressure gradient, whose `p_i B_j + p_j B_i` is
    /// antisymmetric too, and the Riemann solver, whose `D_ij` is symmetric, alone and with it).
    #[test]
    fn internal_forces_conserve_momentum() {
        use crate::case::{PressureGradient, Riemann};
        for (method, gradient, riemann) in [
            (
                DensityMethod::SummationCorrected,
                PressureGradient::Standard,
                Riemann::None,
            ),
            (
                DensityMethod::Continuity,
                PressureGradient::Standard,
                Riemann::None,
            ),
            (
                DensityMethod::SummationCorrected,
                PressureGradient::Corrected,
                Riemann::None,
            ),
            (
                DensityMethod::SummationCorrected,
                PressureGradient::Standard,
                Riemann::LowDissipation,
            ),
            (
                DensityMethod::Continuity,
                PressureGradient::Corrected,
                Riemann::LowDissipation,
            ),
        ] {
            let p = FluidParams {
                pressure_gradient: gradient,
                riemann,
                ..params(method)
            };
            let bx = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.2, 0.2));
            let mut rnd = crate::physics::params::testing::uniform(99);
            let pts: Vec<Vect<2>> = fill_box(&bx, p.dx)
                .into_iter()
                .map(|x| x + Vect::<2>::new(rnd(), rnd()) * (0.3 * p.dx))
                .collect();
            let n = pts.len();
            let mut state = FluidState::at_rest(pts, p.rho0);
            for i in 0..n {
                state.vel[i] = Vect::<2>::new(rnd(), rnd());
                state.rho[i] = 1000.0 * (1.0 + 0.01 * rnd());
            }
            let s = CpuFluid::from_state(
                p.clone(),
                state,
                WallState::fixed(Vec::new(), 1000.0),
                bx.grown(0.05),
            );
            let total: Vect<2> = s.fluid.acc.iter().map(|a| a * p.mass).sum();
            let scale: f32 = s.fluid.acc.iter().map(|a| a.norm() * p.mass).sum();
            assert!(
                total.norm() < 1e-5 * scale,
                "{method:?}, {gradient:?}, {riemann:?}: {total} vs {scale}"
            );
        }
    }
}

#[cfg(test)]
mod stability_tests {
    use super::*;
    use crate::case::DensityMethod;
    use sph_core::lattice::fill_box;

    /// `state` as a free block (no walls, the grid around `bx`) after `steps` adaptive steps.
    fn free_block(
        p: &FluidParams<2>,
        state: FluidState<2>,
        bx: Aabb<2>,
        steps: usize,
    ) -> CpuFluid<2> {
        let mut s = CpuFluid::from_state(
            p.clone(),
            state,
            WallState::fixed(Vec::new(), 1000.0),
            bx.grown(0.2),
        );
        let mut st = s.stats();
        for _ in 0..steps {
            let dt =
                crate::physics::timestep::stable_dt(p.h(), p.c0, p.nu, p.cfl, st.u_max, st.a_max);
            st = s.step(dt);
        }
        s
    }

    /// A free block of fluid, no gravity, no walls, small random velocities: nothing drives the flow,
    /// so its kinetic energy must not grow (viscosity dissipates it), for every density method, and
    /// with the low-dissipation Riemann solver in place of the artificial viscosity.
    #[test]
    fn disturbed_free_block_does_not_gain_energy() {
        use crate::case::Riemann;
        for (density, riemann) in [
            (DensityMethod::SummationCorrected, Riemann::None),
            (DensityMethod::Continuity, Riemann::None),
            (DensityMethod::SummationCorrected, Riemann::LowDissipation),
            (DensityMethod::Continuity, Riemann::LowDissipation),
        ] {
            let p = FluidParams {
                nu: 1e-6,
                alpha: 0.02,
                density,
                riemann,
                ..crate::physics::params::testing::params_2d()
            };
            let dx = p.dx;
            let bx = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.3, 0.3));
            let mut state = FluidState::at_rest(fill_box(&bx, dx), 1000.0);
            let mut rnd = crate::physics::params::testing::uniform(5);
            for v in state.vel.iter_mut() {
                let a = rnd();
                let b = rnd();
                *v = Vect::<2>::new(a, b) * 0.1;
            }
            let e0: f32 = state.vel.iter().map(|v| v.norm_squared()).sum();
            let s = free_block(&p, state, bx, 400);
            let e1: f32 = s.fluid.vel.iter().map(|v| v.norm_squared()).sum();
            assert!(
                e1.is_finite() && e1 <= e0,
                "{density:?}, {riemann:?}: kinetic energy {e0} -> {e1}"
            );
        }
    }

    /// The hot passes run compiled for x86-64-v3 where the processor has it (`sph_core::isa`); the
    /// two paths must give the same bits (Rust neither fuses nor reorders floating-point operations).
    /// A disordered block with random velocities, 60 steps on each path from the same state, for the
    /// standard pass and for the corrected gradient with the Riemann solver and continuity density:
    /// positions, velocities, densities, pressures and accelerations compared bit by bit. On a
    /// processor without x86-64-v3 both runs take the baseline path (the test says so).
    #[test]
    fn isa_paths_agree_to_the_bit() {
        use crate::case::{PressureGradient, Riemann};
        let base = crate::physics::params::testing::params_2d();
        let bx = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.2, 0.2));
        for (density, pressure_gradient, riemann) in [
            (
                DensityMethod::SummationCorrected,
                PressureGradient::Standard,
                Riemann::None,
            ),
            (
                DensityMethod::Continuity,
                PressureGradient::Corrected,
                Riemann::LowDissipation,
            ),
        ] {
            let p = FluidParams {
                density,
                pressure_gradient,
                riemann,
                ..base.clone()
            };
            let mut rnd = crate::physics::params::testing::uniform(23);
            let pts: Vec<Vect<2>> = fill_box(&bx, p.dx)
                .into_iter()
                .map(|x| x + Vect::<2>::new(rnd(), rnd()) * (0.2 * p.dx))
                .collect();
            let mut state = FluidState::at_rest(pts, 1000.0);
            for v in state.vel.iter_mut() {
                *v = Vect::<2>::new(rnd(), rnd()) * 0.5;
            }
            let bits = |s: &CpuFluid<2>| -> Vec<u32> {
                let f = &s.fluid;
                let v = |x: &[Vect<2>]| x.iter().flat_map(|a| [a[0], a[1]]).collect::<Vec<_>>();
                [v(&f.pos), v(&f.vel), v(&f.acc), f.rho.clone(), f.p.clone()]
                    .concat()
                    .iter()
                    .map(|x| x.to_bits())
                    .collect()
            };
            sph_core::isa::force_baseline(true);
            let baseline = bits(&free_block(&p, state.clone(), bx, 60));
            sph_core::isa::force_baseline(false);
            let fast = bits(&free_block(&p, state, bx, 60));
            eprintln!(
                "{density:?}: compared the baseline with {}",
                sph_core::isa::active()
            );
            let differ = baseline.iter().zip(&fast).filter(|(a, b)| a != b).count();
            assert_eq!(baseline.len(), fast.len());
            assert_eq!(
                differ,
                0,
                "{density:?}: {differ} of {} values differ",
                fast.len()
            );
        }
    }

    /// Particle shifting (delta-plus) regularises a disordered block: 900 particles displaced by up to
    /// 0.1 dx at random, random velocities up to 0.05 m/s, no gravity, no walls, 300 steps. The
    /// zero-order consistency error `h |sum_j V_j gradW_ij|` (0 on a perfect lattice) of the particles
    /// away from the block's edges must fall to less than a fifth of what the same run reaches
    /// without shifting (measured: 1.9e-2 against 0.32, a seventeenth; without shifting the block
    /// also breaks up, its kinetic energy 26 times the initial against 4.9 times with it).
    #[test]
    fn shifting_regularises_a_disordered_block() {
        let base = crate::physics::params::testing::params_2d();
        let (dx, kernel) = (base.dx, base.kernel);
        let bx = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.3, 0.3));
        let mut disorder = Vec::new();
        for shifting in [
            crate::case::Shifting::None,
            crate::case::Shifting::DeltaPlus,
        ] {
            let p = FluidParams {
                nu: 1e-6,
                alpha: 0.02,
                shifting,
                ..base.clone()
            };
            let mut rnd = crate::physics::params::testing::uniform(17);
            let pts: Vec<Vect<2>> = fill_box(&bx, dx)
                .into_iter()
                .map(|x| x + Vect::<2>::new(rnd(), rnd()) * (0.2 * dx))
                .collect();
            let mut state = FluidState::at_rest(pts, 1000.0);
            for v in state.vel.iter_mut() {
                *v = Vect::<2>::new(rnd(), rnd()) * 0.1;
            }
            let e0: f32 = state.vel.iter().map(|v| v.norm_squared()).sum();
            let s = free_block(&p, state, bx, 300);
            let e1: f32 = s.fluid.vel.iter().map(|v| v.norm_squared()).sum();
            assert!(e1.is_finite(), "{shifting:?}: kinetic energy {e0} -> {e1}");
            // the zero-order error from the last evaluation's lists, inside the block's core
            let core = bx.grown(-3.0 * kernel.support());
            let (mut sum, mut n) = (0.0f64, 0usize);
            for (ci, list) in s.lists.iter().enumerate() {
                for kk in 0..list.offs.len() / 2 {
                    let i = ci * density::CHUNK + kk;
                    let xi = s.fluid.pos[i];
                    if !core.contains(&xi, 0.0) {
                        continue;
                    }
                    let (fluid, _) = list.ranges(kk);
                    let mut g = Vect::<2>::zeros();
                    for (&j, &gf) in list.j[fluid.clone()].iter().zip(&list.gf[fluid]) {
                        let j = j as usize;
                        g += (xi - s.fluid.pos[j]) * (gf * p.mass / s.fluid.rho[j]);
                    }
                    sum += (g.norm() * p.h()).powi(2) as f64;
                    n += 1;
                }
            }
            assert!(n > 100, "{n} particles in the core");
            let rms = (sum / n as f64).sqrt();
            eprintln!("{shifting:?}: zero-order error RMS {rms:.4e} over {n} particles, kinetic energy {e0:.3e} -> {e1:.3e}");
            disorder.push(rms);
        }
        assert!(
            disorder[1] < 0.2 * disorder[0],
            "shifting: {:.3e}, none: {:.3e}",
            disorder[1],
            disorder[0]
        );
    }
}
