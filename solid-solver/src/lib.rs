//! Spillway's elastic solid solver: total-Lagrangian SPH with corotated linear elasticity (physics in
//! `docs/physics.md`, "Solid").
//!
//! The `[solid]` schema, material, shared checks, probe comparisons, outputs, checkpoint framing and the
//! coupled window loop are every solid's (`solid_core`); this crate is the SPH solid's physics:
//!
//! * [`setup`]: the SPH parameters on the shared setup (the lattice is the particles); [`rotation`]:
//!   Mueller et al. 2016 rotation extraction.
//! * [`solver`]: the particles, reference neighbour lists and the kick-drift-kick step ([`solver::Solid`],
//!   whose external force array the coupler fills).
//! * [`run`]: the standalone loop, particle outputs and summary;
//!   [`checkpoint`]: checkpoints of the standalone loop and restart from them;
//!   [`bench`]: particle-steps/s.
//! * [`interface`], [`participant`]: the same physics as one side of a coupled run.
//!
//! State is kept in `f64` and in 3-vectors (z = 0 in 2D) so that 2D (plane strain) and 3D share one code
//! path; `D` selects the neighbour search, the plane-strain padding and the outputs.

pub mod bench;
pub mod checkpoint;
pub mod interface;
pub mod participant;
pub mod rotation;
pub mod run;
pub mod setup;
pub mod solver;
