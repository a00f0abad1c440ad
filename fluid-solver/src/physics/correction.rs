//! The kernel-gradient correction of the pressure gradient (`numerics.pressure_gradient =
//! "corrected"`; Bonet & Lok 1999, in the antisymmetric form of SPHinXsys (Zhang, Hu & Adams)).
//!
//! `M_i = sum_j V_j (x_j - x_i) (x) gradW_ij = -sum_j V_j W'(r)/r r_ij (x) r_ij` over every neighbour
//! (fluid, walls, structure; `V_j = m_j / rho_j`), symmetric. On a full lattice at `h = 1.3 dx` it is
//! about `0.964 I` (the standard SPH gradient's shortfall that leaves the tank at rest 2.7% over
//! `rho g depth`), at a flat free surface about half that. The pressure term becomes
//!
//! `dv_i/dt = -sum_j m (p_i B_j + p_j B_i) gradW_ij / (rho_i rho_j)`,   `B = M^-1`,
//!
//! antisymmetric in `i, j` (momentum conserved), exact for a linear pressure field in `B_i` whatever
//! the support. A wall (or structure) neighbour carries no `B` of its own and takes the fluid
//! particle's: `(p_i + p_w) B_i gradW_iw`, and the structure feels minus that.
//!
//! Where the support is badly truncated (a splash of a few particles) `M` is near singular; there
//! `B` blends to the identity (the standard form): `B = (w M + (1 - w) I)^-1`, `w` rising linearly in
//! `det(M)` from 0 at `det = 0.2^D` to 1 at `det = 0.4^D` (`det^(1/D)` is about 0.96 on a full
//! lattice, 0.5 at a flat surface, 0.25 at a corner). Our choice: a full correction down to a
//! quarter-plane's support, none for the isolated particles where the inverse is noise; in `det`
//! rather than its root so that both backends compute it without `pow`.

use nalgebra::SMatrix;
use sph_core::{Real, Vect};

/// A `D x D` matrix of the solver's precision.
pub type Mat<const D: usize> = SMatrix<Real, D, D>;

/// `det(M)^(1/D)` below which `B` is the identity.
pub const BLEND_LOW: Real = 0.2;
/// `det(M)^(1/D)` above which `B = M^-1`.
pub const BLEND_HIGH: Real = 0.4;

/// Adds to `m` the moment term of a neighbour at `r = x_i - x_j` with `W'(r)/r` = `gf` and volume
/// `v`: `m -= r r^T (v gf)` (the products `r_a r_b` first, as the shaders' `moment_add`).
#[inline(always)]
pub fn add_moment<const D: usize>(m: &mut Mat<D>, r: &Vect<D>, v: Real, gf: Real) {
    *m -= (r * r.transpose()) * (v * gf);
}

/// The blend's range of `det(M)`: `(0.2^D, 0.4^D)`, written as the shaders write them.
pub fn blend_range(d: usize) -> (Real, Real) {
    match d {
        1 => (BLEND_LOW, BLEND_HIGH),
        2 => (0.04, 0.16),
        _ => (0.008, 0.064),
    }
}

/// `B` from `M` (see the module's text); the identity where `M` is singular or not finite.
pub fn correction<const D: usize>(m: &Mat<D>) -> Mat<D> {
    let det = determinant(m);
    // (NaN is neither positive nor finite)
    if det.is_nan() || det <= 0.0 || !det.is_finite() {
        return Mat::<D>::identity();
    }
    let (lo, hi) = blend_range(D);
    let w = ((det - lo) / (hi - lo)).clamp(0.0, 1.0);
    if w <= 0.0 {
        return Mat::<D>::identity();
    }
    let blended = if w >= 1.0 {
        *m
    } else {
        m * w + Mat::<D>::identity() * (1.0 - w)
    };
    inverse(&blended).unwrap_or_else(Mat::<D>::identity)
}

/// The determinant of a 1x1, 2x2 or 3x3 matrix (explicit, as the GPU twin computes it).
pub fn determinant<const D: usize>(m: &Mat<D>) -> Real {
    match D {
        1 => m[(0, 0)],
        2 => m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)],
        3 => {
            m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
                - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
                + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)])
        }
        _ => unreachable!("fluid dimension is 2 or 3"),
    }
}

/// The inverse by cofactors (`None` when the determinant is zero or not finite).
pub fn inverse<const D: usize>(m: &Mat<D>) -> Option<Mat<D>> {
    let det = determinant(m);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv_det = 1.0 / det;
    let mut out = Mat::<D>::zeros();
    match D {
        1 => out[(0, 0)] = inv_det,
        2 => {
            out[(0, 0)] = m[(1, 1)] * inv_det;
            out[(0, 1)] = -m[(0, 1)] * inv_det;
            out[(1, 0)] = -m[(1, 0)] * inv_det;
            out[(1, 1)] = m[(0, 0)] * inv_det;
        }
        3 => {
            for r in 0..3 {
                for c in 0..3 {
                    // cofactor of (c, r): the adjugate's (r, c)
                    let (r1, r2) = ((c + 1) % 3, (c + 2) % 3);
                    let (c1, c2) = ((r + 1) % 3, (r + 2) % 3);
                    out[(r, c)] = (m[(r1, c1)] * m[(r2, c2)] - m[(r1, c2)] * m[(r2, c1)]) * inv_det;
                }
            }
        }
        _ => unreachable!("fluid dimension is 2 or 3"),
    }
    Some(out)
}

/// Whether the smallest eigenvalue of the symmetric `m` is below `t` (not above it): `m - t I` is not
/// positive definite, by Sylvester's criterion on its leading principal minors. Polynomial, so both
/// backends decide alike (the shaders' `eigen_below`, same operations); a matrix with a NaN is below
/// any `t` (every comparison fails). The free-surface tests of particle shifting use it: Marrone et
/// al. 2010's indicator `lambda` is `M`'s smallest eigenvalue, about 0.96 inside the fluid and 0.5 at a
/// flat free surface, and its closed form in 3D would need `acos`, which the GPU cannot match.
// (`!(x > 0)` on purpose: true for NaN, which `x <= 0` is not)
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn min_eigenvalue_below<const D: usize>(m: &Mat<D>, t: Real) -> bool {
    let a = m[(0, 0)] - t;
    if D == 1 {
        return !(a > 0.0);
    }
    let b = m[(1, 1)] - t;
    let xy = m[(0, 1)];
    let minor2 = a * b - xy * xy;
    if D == 2 {
        return !(a > 0.0 && minor2 > 0.0);
    }
    let c = m[(2, 2)] - t;
    let (xz, yz) = (m[(0, 2)], m[(1, 2)]);
    let det = a * (b * c - yz * yz) - xy * (xy * c - yz * xz) + xz * (xy * yz - b * xz);
    !(a > 0.0 && minor2 > 0.0 && det > 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inverse times the matrix is the identity (2D, 3D, a non-symmetric 3x3 too).
    #[test]
    fn inverse_is_the_inverse() {
        let a2 = Mat::<2>::new(0.9, 0.1, 0.1, 0.5);
        let e2 = inverse(&a2).unwrap() * a2 - Mat::<2>::identity();
        assert!(e2.abs().max() < 1e-6, "{e2}");
        let a3 = Mat::<3>::new(0.9, 0.1, -0.2, 0.05, 0.5, 0.1, 0.3, -0.1, 0.7);
        let e3 = inverse(&a3).unwrap() * a3 - Mat::<3>::identity();
        assert!(e3.abs().max() < 1e-6, "{e3}");
        assert!((determinant(&a3) - a3.determinant()).abs() < 1e-6);
    }

    /// Sylvester's test agrees with the smallest eigenvalue on random symmetric matrices (thresholds
    /// away from the eigenvalue by more than round-off), and a NaN matrix is below.
    #[test]
    fn eigenvalue_below_threshold() {
        let mut rnd = crate::physics::params::testing::uniform(3);
        let mut checked = 0;
        for _ in 0..2000 {
            let (a, b, c) = (0.5 + rnd(), 0.5 + rnd(), 0.5 + rnd());
            let (d, e, f) = (0.4 * rnd(), 0.4 * rnd(), 0.4 * rnd());
            let m3 = Mat::<3>::new(a, d, f, d, b, e, f, e, c);
            let m2 = Mat::<2>::new(a, d, d, b);
            for t in [0.4, 0.75] {
                let l3 = m3.symmetric_eigenvalues().min();
                if (l3 - t).abs() > 1e-4 {
                    assert_eq!(min_eigenvalue_below(&m3, t), l3 < t, "{m3} at {t}");
                    checked += 1;
                }
                let l2 = m2.symmetric_eigenvalues().min();
                if (l2 - t).abs() > 1e-4 {
                    assert_eq!(min_eigenvalue_below(&m2, t), l2 < t, "{m2} at {t}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 7000);
        assert!(min_eigenvalue_below(
            &(Mat::<3>::identity() * Real::NAN),
            0.4
        ));
        assert!(!min_eigenvalue_below(&(Mat::<2>::identity() * 0.96), 0.75));
    }

    /// Full support: `B = M^-1`; isolated particle: the identity; in between continuous.
    #[test]
    fn blend_limits() {
        let full = Mat::<2>::identity() * 0.964;
        let b = correction(&full);
        assert!((b[(0, 0)] - 1.0 / 0.964).abs() < 1e-6);
        assert_eq!(
            correction(&(Mat::<2>::identity() * 0.1)),
            Mat::<2>::identity()
        );
        assert_eq!(correction(&Mat::<2>::zeros()), Mat::<2>::identity());
        // continuous at both ends of the blend (det = c^2 in 2D)
        for c in [BLEND_LOW, BLEND_HIGH] {
            let lo = correction(&(Mat::<2>::identity() * (c - 1e-5)));
            let hi = correction(&(Mat::<2>::identity() * (c + 1e-5)));
            assert!((lo - hi).abs().max() < 1e-3, "at {c}: {lo} vs {hi}");
        }
    }
}
