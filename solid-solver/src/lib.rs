//! Spillway's elastic solid solver: total-Lagrangian SPH with corotated linear elasticity (physics in
//! `docs/physics.md`, "Solid").
//!
//! * [`case`]: the `[solid]` case schema and defaults; [`material`]: the elastic moduli, checked.
//! * [`setup`]: from a case file to checked particles; [`rotation`]: Mueller et al. 2016 rotation
//!   extraction.
//! * [`solver`]: the particles, reference neighbour lists and the kick-drift-kick step ([`solver::Solid`],
//!   whose external force array the coupler fills).
//! * [`analytic`]: Euler-Bernoulli references; [`run`]: the standalone loop, outputs and summary;
//!   [`checkpoint`]: checkpoints of the standalone loop and restart from them;
//!   [`bench`]: particle-steps/s.
//! * [`interface`], [`participant`]: the same physics as one side of a coupled run.
//!
//! State is kept in `f64` and in 3-vectors (z = 0 in 2D) so that 2D (plane strain) and 3D share one code
//! path; `D` selects the neighbour search, the plane-strain padding and the outputs.

pub mod analytic;
pub mod bench;
pub mod case;
pub mod checkpoint;
pub mod interface;
pub mod material;
pub mod participant;
pub mod rotation;
pub mod run;
pub mod setup;
pub mod solver;
