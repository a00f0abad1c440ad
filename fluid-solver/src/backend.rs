//! The seam between the stepping loop and a compute backend: the loop, outputs and probes only see
//! this trait.

use sph_core::{Real, Vect};

use crate::state::{FluidState, StructureMotion, WallState};

/// What one step tells the loop.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepStats {
    /// Largest fluid speed, m/s.
    pub u_max: Real,
    /// Largest fluid acceleration, m/s^2.
    pub a_max: Real,
}

/// A fluid backend (CPU now; the GPU implements the same).
pub trait FluidBackend<const D: usize> {
    /// Name for logs and `summary.json` (`"cpu (rayon, N threads, x86-64-v3)"`, the last the
    /// instruction set of the hot passes, `sph_core::isa`).
    fn describe(&self) -> String;
    /// One kick-drift-kick step of `dt` seconds.
    fn step(&mut self, dt: Real) -> StepStats;
    /// Speed and acceleration maxima of the current state.
    fn stats(&self) -> StepStats;
    /// The error that stopped the backend, if one did (a rank of a run on ranks that stopped): its
    /// step then returned NaN statistics, and `state` the last state it had.
    fn failure(&mut self) -> Option<anyhow::Error> {
        None
    }
    /// Sets the gravity used from the next step on (the gravity ramp), m/s^2.
    fn set_gravity(&mut self, g: Vect<D>);
    /// The reorder phase (steps since the particles were last put in cell order), which an exact
    /// checkpoint needs; `None` where the backend cannot be checkpointed exactly yet.
    fn reorder_phase(&self) -> Option<u32> {
        None
    }
    /// The current particles (a GPU backend downloads them here; call only at probe and output times).
    fn state(&mut self) -> (&FluidState<D>, &WallState<D>);
    /// A backend on ranks asked for pieces writes the particle output `stem` (a path without its
    /// extension) as one VTU file per rank, `<stem>_r<K>.vtu` ([`crate::output::piece_name`]), and
    /// returns how many; `None` (every other backend): the loop writes [`FluidBackend::state`] as one
    /// file.
    fn write_pieces(&mut self, _stem: &std::path::Path) -> Option<anyhow::Result<usize>> {
        None
    }
    /// A backend on ranks samples `probes` at time `t` from only the particles they read, gathered
    /// on rank 0 ([`crate::probes::Footprint`]); `None` (every other backend, or when the whole state
    /// is at hand already): the loop samples [`FluidBackend::state`].
    fn sample_probes(
        &mut self,
        _probes: &[crate::probes::Probe<D>],
        _params: &crate::physics::params::FluidParams<D>,
        _domain: &sph_core::lattice::Aabb<D>,
        _t: f64,
    ) -> Option<Vec<f64>> {
        None
    }
}

/// A backend whose last wall particles are a structure that moves (docs/physics.md, "Fluid-structure
/// coupling"): moved by the solid once per window in a coupled run, or by the case's `[[fluid.motion]]`
/// in a standalone one, it returns the fluid's force on each. Within window `n` the structure moves
/// as `x + v tau + a tau^2 / 2`, `v + a tau` from the state given at the window's start (`tau` the
/// time since `t_n`), so a GPU backend needs that state only once per window and the forces only at
/// its end.
pub trait MovingWalls<const D: usize>: FluidBackend<D> {
    /// Number of structure particles.
    fn structure_count(&self) -> usize;
    /// The structure's positions, velocities and (constant over the window) accelerations at the
    /// window's start, in interface order.
    fn begin_structure_window(&mut self, base: &StructureMotion<D>);
    /// Places the structure `tau` seconds into the window and takes one step of `dt`.
    fn step_coupled(&mut self, dt: Real, tau: Real) -> StepStats;
    /// The fluid's force on each structure particle (N, N/m in 2D) from the last evaluation, in
    /// interface order.
    fn structure_forces(&mut self, out: &mut Vec<Vect<D>>);
}

/// A backend that can take part in a coupled run: moving walls, and exact snapshots for the implicit
/// schemes.
pub trait CoupledFluid<const D: usize>: MovingWalls<D> {
    /// An exact in-memory copy of the state at a window's start (implicit schemes repeat the window
    /// from it).
    type Snapshot;
    /// The snapshot of the state now.
    fn save_snapshot(&mut self) -> Self::Snapshot;
    /// Back to a snapshot of this backend.
    fn restore_snapshot(&mut self, s: &Self::Snapshot);
}

/// Which backend a run or benchmark uses (`--backend`).
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    /// The rayon CPU backend.
    #[default]
    Cpu,
    /// The wgpu backend (needs an adapter: a GPU, or lavapipe on Linux).
    Gpu,
}
