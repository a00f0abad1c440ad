//! Shared SPH primitives of Spillway: smoothing kernels ([`kernel`]), the neighbour grid ([`grid`]),
//! the neighbour filter ([`filter`]), lattice generation for boxes ([`lattice`]), the domain
//! decomposition for ranks ([`decomp`]) and the hot loops' instruction set, chosen at run time
//! ([`isa`]).
//! Nothing here knows about GPUs or inter-process communication; case files, outputs, checkpoints and
//! the command line are `spillway-infra`'s.

pub mod decomp;
pub mod filter;
pub mod grid;
pub mod isa;
pub mod kernel;
pub mod lattice;

/// Floating-point type of particle state (`f32`, as on the GPU).
pub type Real = f32;

/// A `D`-dimensional vector of [`Real`]; `D` is 2 or 3.
pub type Vect<const D: usize> = nalgebra::SVector<Real, D>;

/// Converts a slice of `f64` (as read from a case file) into a [`Vect`]. Missing components are zero.
pub fn vect_from<const D: usize>(values: &[f64]) -> Vect<D> {
    Vect::<D>::from_fn(|i, _| values.get(i).copied().unwrap_or(0.0) as Real)
}

/// Returns the three components of `v`, with z = 0 in 2D (the layout of VTK files and of the interface).
pub fn to_xyz<const D: usize>(v: &Vect<D>) -> [Real; 3] {
    let mut out = [0.0; 3];
    for (o, x) in out.iter_mut().zip(v.iter()) {
        *o = *x;
    }
    out
}
