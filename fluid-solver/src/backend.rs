//! The seam between the stepping loop and a compute backend: the loop, outputs and probes only see
//! this trait.

use sph_core::{Real, Vect};

use crate::state::{FluidState, WallState};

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
    /// Name for logs and `summary.json` (`"cpu (rayon, N threads)"`).
    fn describe(&self) -> String;
    /// One kick-drift-kick step of `dt` seconds.
    fn step(&mut self, dt: Real) -> StepStats;
    /// Speed and acceleration maxima of the current state.
    fn stats(&self) -> StepStats;
    /// Sets the gravity used from the next step on (the gravity ramp), m/s^2.
    fn set_gravity(&mut self, g: Vect<D>);
    /// The reorder phase (steps since the particles were last put in cell order), which an exact
    /// checkpoint needs; `None` where the backend cannot be checkpointed exactly yet.
    fn reorder_phase(&self) -> Option<u32> {
        None
    }
    /// The current particles (a GPU backend downloads them here; call only at probe and output times).
    fn state(&mut self) -> (&FluidState<D>, &WallState<D>);
}

/// Which backend a run or benchmark uses (`--backend`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendKind {
    /// The rayon CPU backend.
    #[default]
    Cpu,
    /// The wgpu backend (needs an adapter: a GPU, or lavapipe on Linux).
    Gpu,
}
