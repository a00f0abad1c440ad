//! Spillway's weakly-compressible SPH fluid solver (physics in `docs/physics.md`, "Fluid").
//!
//! * [`case`]: the case-file schema; [`setup`]: checking it and building the particles.
//! * [`physics`]: the formulas shared by the backends (EOS, time step, resolved parameters).
//! * [`backend`]: the trait the stepping loop drives; [`cpu`]: the rayon backend; [`gpu`]: the wgpu backend.
//! * [`probes`], [`output`], [`run`]: sampling, writing and the standalone loop; [`participant`]: the
//!   same physics as one side of a coupled run.
//! * [`bench`]: the particle-steps/s benchmark; [`ranks`]: the CPU fluid on ranks (domain decomposition).

pub mod backend;
pub mod bench;
pub mod case;
pub mod checkpoint;
pub mod cpu;
pub mod gpu;
pub mod moving;
pub mod output;
pub mod participant;
pub mod physics;
pub mod probes;
pub mod ranks;
pub mod run;
pub mod setup;
pub mod state;
