//! Spillway's finite-element elastic solid (`fem-solid`): a second solid solver beside the SPH one,
//! reading the same `[solid]` table (plus `[solid.fem]`) and speaking the same participant interface, so
//! that any solid or coupled case runs with either (physics in `docs/physics.md`, "Finite-element
//! solid").
//!
//! The `[solid]` schema and checks, probes and their comparisons, outputs, checkpoint framing and the
//! coupled window loop are every solid's (`solid_core`); this crate is the finite-element physics:
//!
//! * [`case`]: `[solid.fem]`, this solver's own section.
//! * [`element`]: tensor-product Lagrange elements (Q4/Q9, hex8/hex27) and Gauss rules.
//! * [`mesh`]: structured meshes of the blocks, shared nodes, clamps, point location; isoparametric
//!   elements of a mesh read from a file ([`gmsh`]: MSH 4.1, physical groups).
//! * [`constitutive`]: corotated linear and Saint Venant-Kirchhoff laws with their tangents.
//! * [`solver`]: total-Lagrangian assembly, implicit Newmark, Newton on faer's sparse LU.
//! * [`interface`]: the points exchanged with the fluid, shape-function interpolation and force spreading.
//! * [`setup`]: from a case file to a checked mesh; [`output`]: the mesh as VTU cells;
//!   [`run`]: the standalone loop and summary; [`participant`]: one side of a coupled run;
//!   [`checkpoint`]: checkpoints and restarts; [`bench`]: steps per second.

pub mod bench;
pub mod case;
pub mod checkpoint;
pub mod constitutive;
pub mod element;
pub mod gmsh;
pub mod interface;
pub mod mesh;
pub mod output;
pub mod participant;
pub mod run;
pub mod setup;
pub mod solver;
