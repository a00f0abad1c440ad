//! The infrastructure every Spillway solver and the coupler share, none of it SPH: the case-file loader
//! with located errors and the shared case header ([`case`]), the output writers, the checkpoint
//! container and framing ([`io`]), the solvers' shared command line ([`cli`]) and the memory budget a
//! case is sized against before anything is made ([`budget`]). The SPH primitives (kernels, cell
//! lists, lattices) are `sph-core`'s.

pub mod budget;
pub mod case;
pub mod cli;
pub mod io;
