//! Particle lattices: regular (square/cubic) particle placements filling boxes.

use crate::{Real, Vect};

/// An axis-aligned box `[min, max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb<const D: usize> {
    /// Lower corner.
    pub min: Vect<D>,
    /// Upper corner.
    pub max: Vect<D>,
}

impl<const D: usize> Aabb<D> {
    /// The box `[min, max]`.
    pub fn new(min: Vect<D>, max: Vect<D>) -> Self {
        Self { min, max }
    }

    /// Whether `x` lies inside (boundary included, with tolerance `tol`).
    pub fn contains(&self, x: &Vect<D>, tol: Real) -> bool {
        (0..D).all(|d| x[d] >= self.min[d] - tol && x[d] <= self.max[d] + tol)
    }

    /// Whether the two boxes overlap with a volume, not only touching faces (tolerance `tol`).
    pub fn overlaps(&self, other: &Self, tol: Real) -> bool {
        (0..D).all(|d| self.min[d] < other.max[d] - tol && other.min[d] < self.max[d] - tol)
    }

    /// The smallest box holding both.
    pub fn union(&self, other: &Self) -> Self {
        Self {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }

    /// This box grown by `margin` on every side.
    pub fn grown(&self, margin: Real) -> Self {
        Self {
            min: self.min.add_scalar(-margin),
            max: self.max.add_scalar(margin),
        }
    }
}

/// Number of lattice sites of spacing `dx` across a length `len` (a tolerance of 1e-4 dx absorbs the
/// rounding of lengths such as 0.146 / 0.002).
pub fn sites_across(len: Real, dx: Real) -> usize {
    ((len / dx) as f64 + 1e-4).floor().max(0.0) as usize
}

/// Lattice points `min + (i + 1/2) dx` filling `bx`, x fastest.
pub fn fill_box<const D: usize>(bx: &Aabb<D>, dx: Real) -> Vec<Vect<D>> {
    let mut n = [0usize; D];
    for d in 0..D {
        n[d] = sites_across(bx.max[d] - bx.min[d], dx);
    }
    let total: usize = n.iter().product();
    let mut out = Vec::with_capacity(total);
    for lin in 0..total {
        let mut rest = lin;
        let mut x = bx.min;
        for d in 0..D {
            let i = rest % n[d];
            rest /= n[d];
            x[d] = bx.min[d] + (i as Real + 0.5) * dx;
        }
        out.push(x);
    }
    out
}

/// Lattice points of a container around the inner box `inner`: `layers` layers of spacing `dx` outside
/// every face except the `open` ones. `open[d] = (low_open, high_open)` for axis `d`.
pub fn container_walls<const D: usize>(
    inner: &Aabb<D>,
    dx: Real,
    layers: usize,
    open: [(bool, bool); D],
) -> Vec<Vect<D>> {
    let thick = layers as Real * dx;
    let mut outer = *inner;
    for d in 0..D {
        if !open[d].0 {
            outer.min[d] -= thick;
        }
        if !open[d].1 {
            outer.max[d] += thick;
        }
    }
    let eps = 1e-3 * dx;
    fill_box(&outer, dx)
        .into_iter()
        .filter(|x| (0..D).any(|d| x[d] < inner.min[d] - eps || x[d] > inner.max[d] + eps))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_fill_counts() {
        let b = Aabb::<2>::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.146, 0.292));
        assert_eq!(fill_box(&b, 0.002).len(), 73 * 146);
    }

    #[test]
    fn container_has_layers_and_open_top() {
        let inner = Aabb::<2>::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.1, 0.1));
        let w = container_walls(&inner, 0.01, 3, [(false, false), (false, true)]);
        // bottom: 16 x 3, sides: 2 x 3 x 10
        assert_eq!(w.len(), 16 * 3 + 2 * 3 * 10);
        assert!(w.iter().all(|x| !inner.contains(x, -1e-6)));
    }
}
