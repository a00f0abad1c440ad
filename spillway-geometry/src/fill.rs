//! Shapes on the particle lattice: a filled body, or the wall layers outside a surface.
//!
//! Sites lie at `anchor + (i + 1/2) dx`. A box anchored at its own `min` (the default) keeps the rule
//! boxes always had: the lattice cells that fit inside it, so every box case gives the particles it did.
//! Any other shape takes the sites inside it or on its surface ([`Shape::contains`]); wall layers take
//! the sites strictly outside, so no site is claimed twice. Sites come out x fastest,
//! then y, then z, in the same order on every run.

use rayon::prelude::*;

use crate::shape::{Primitive, Shape, P3};

/// Sites across a length: the budget's count (a tolerance of 1e-4 dx absorbs the rounding of lengths
/// such as 0.146 / 0.002), the rule boxes have always been filled by.
fn sites_across(len: f64, dx: f64) -> usize {
    spillway_infra::budget::sites(len, dx) as usize
}

/// The lattice anchored at `anchor` over the box `[lo, hi]`: the first site index and count per axis.
fn span(lo: P3, hi: P3, anchor: P3, dx: f64, dim: usize) -> ([i64; 3], [usize; 3]) {
    let mut first = [0i64; 3];
    let mut n = [1usize; 3];
    for d in 0..dim {
        let a = ((lo[d] - anchor[d]) / dx - 0.5).floor() as i64;
        let b = ((hi[d] - anchor[d]) / dx - 0.5).ceil() as i64;
        first[d] = a;
        n[d] = (b - a + 1).max(0) as usize;
    }
    (first, n)
}

/// The lattice sites anchored at `anchor` (`anchor + (i + 1/2) dx`) in the box `[lo, hi]` (first `dim`
/// components) that `keep` accepts, x fastest; `keep` runs in parallel.
pub fn lattice_sites(
    lo: P3,
    hi: P3,
    anchor: P3,
    dx: f64,
    dim: usize,
    keep: impl Fn(P3) -> bool + Sync,
) -> Vec<P3> {
    let (first, n) = span(lo, hi, anchor, dx, dim);
    let total = n[0] * n[1] * n[2];
    (0..total)
        .into_par_iter()
        .filter_map(|lin| {
            let idx = [lin % n[0], (lin / n[0]) % n[1], lin / (n[0] * n[1])];
            let mut p = [0.0; 3];
            for d in 0..dim {
                p[d] = anchor[d] + ((first[d] + idx[d] as i64) as f64 + 0.5) * dx;
            }
            keep(p).then_some(p)
        })
        .collect()
}

/// Whether this shape's base is a box on its own lattice (anchored at its `min`).
fn own_box(shape: &Shape) -> Option<(P3, P3)> {
    match shape.base {
        Primitive::Box { min, max } if min == shape.anchor => Some((min, max)),
        _ => None,
    }
}

/// Number of lattice sites a fill of `shape` will hold, estimated before generating any (for the
/// memory check): exact for a box, the measure over `dx^dim` (plus a boundary layer) otherwise.
pub fn estimate_fill(shape: &Shape, dx: f64) -> f64 {
    if let Some((min, max)) = shape.as_box() {
        return spillway_infra::budget::box_sites(&min[..shape.dim], &max[..shape.dim], dx);
    }
    let cell = dx.powi(shape.dim as i32);
    (shape.base.measure(shape.dim) + shape.base.boundary_measure(shape.dim) * dx) / cell
}

/// Number of sites of `thickness`-deep wall layers outside the surface, estimated (memory check).
pub fn estimate_shell(shape: &Shape, dx: f64, thickness: f64) -> f64 {
    let cell = dx.powi(shape.dim as i32);
    let t = thickness + dx;
    let b = shape.base.boundary_measure(shape.dim);
    // The band of depth t outside a convex surface: P t + pi t^2 (2D), A t + O(t^2) + 4/3 pi t^3 (3D,
    // bounded here by A t + 4 pi t^3); concave surfaces hold less.
    let band = if shape.dim == 2 {
        b * t + std::f64::consts::PI * t * t
    } else {
        b * t + 4.0 * std::f64::consts::PI * t.powi(3)
    };
    band / cell
}

/// The lattice sites filling `shape`.
pub fn fill(shape: &Shape, dx: f64) -> Vec<P3> {
    let dim = shape.dim;
    if let Some((min, max)) = own_box(shape) {
        let mut n = [1usize; 3];
        for d in 0..dim {
            n[d] = sites_across(max[d] - min[d], dx);
        }
        let total = n[0] * n[1] * n[2];
        return (0..total)
            .into_par_iter()
            .filter_map(|lin| {
                let idx = [lin % n[0], (lin / n[0]) % n[1], lin / (n[0] * n[1])];
                let mut p = [0.0; 3];
                for d in 0..dim {
                    p[d] = min[d] + (idx[d] as f64 + 0.5) * dx;
                }
                (!shape.removed(p)).then_some(p)
            })
            .collect();
    }
    let (lo, hi) = shape.bounds();
    lattice_sites(lo, hi, shape.anchor, dx, dim, |p| shape.contains(p))
}

/// The lattice sites of wall layers `thickness` deep outside the base's surface (a container: its
/// inside is left for the fluid), less those inside the removed shapes (an opening).
pub fn shell(shape: &Shape, dx: f64, thickness: f64) -> Vec<P3> {
    let (mut lo, mut hi) = shape.bounds();
    for d in 0..shape.dim {
        lo[d] -= thickness;
        hi[d] += thickness;
    }
    lattice_sites(lo, hi, shape.anchor, dx, shape.dim, |p| {
        shell_holds(shape, thickness, p)
    })
}

/// Whether a container wall of `thickness` around `shape` holds the point `p`: strictly outside the
/// surface (a site on it is the inside's), less than `thickness` from it, not removed.
pub fn shell_holds(shape: &Shape, thickness: f64, p: P3) -> bool {
    let s = shape.base.signed_distance(p, shape.dim);
    s > shape.tol && s < thickness && !shape.removed(p)
}
