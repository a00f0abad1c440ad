//! What every Spillway elastic solid shares, so that a solid solver is its physics and a thin main:
//!
//! * [`case`]: the `[solid]` schema and defaults (solver sections such as `[solid.fem]` are their
//!   owners'); [`material`]: the elastic moduli, checked.
//! * [`setup`]: from a case file to a checked `[solid]` ([`setup::SolidBase`]): the blocks' lattice,
//!   clamps, initial velocity, probes and their references; a solver's own checks join through
//!   [`setup::SolverChecks`].
//! * [`analytic`]: Euler-Bernoulli references; [`record`]: the output folder, probe samples and their
//!   comparison with references (summary errors, plots).
//! * [`interface`]: which lattice points the fluid sees; [`participant`]: the coupled window loop over
//!   [`participant::CoupledSolid`]; [`checkpoint`]: the checkpoint framing; [`cli`]: the shared commands.

pub mod analytic;
pub mod case;
pub mod checkpoint;
pub mod cli;
pub mod interface;
pub mod material;
pub mod participant;
pub mod record;
pub mod setup;

use nalgebra::Matrix3;

/// Von Mises equivalent stress of a (symmetric) Cauchy stress, Pa.
pub fn von_mises(s: &Matrix3<f64>) -> f64 {
    let (a, b, c) = (s[(0, 0)], s[(1, 1)], s[(2, 2)]);
    let sh = s[(0, 1)].powi(2) + s[(1, 2)].powi(2) + s[(0, 2)].powi(2);
    (0.5 * ((a - b).powi(2) + (b - c).powi(2) + (c - a).powi(2)) + 3.0 * sh).sqrt()
}
