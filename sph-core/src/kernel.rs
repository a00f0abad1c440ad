//! Smoothing kernels with compact support `2h`.
//!
//! * Wendland C2 (Wendland 1995; normalisations as in Dehnen & Aly 2012), the default:
//!   `W(q) = a_d (1 - q/2)^4 (2q + 1)`, `a_2 = 7/(4 pi h^2)`, `a_3 = 21/(16 pi h^3)`.
//! * Cubic B-spline (Monaghan & Lattanzio 1985):
//!   `W(q) = a_d (1 - 1.5 q^2 + 0.75 q^3)` for `q < 1`, `a_d 0.25 (2 - q)^3` for `1 <= q < 2`,
//!   `a_2 = 10/(7 pi h^2)`, `a_3 = 1/(pi h^3)`.
//!
//! `grad_i W_ij = W'(r) r_ij / r`; [`Kernel::grad_factor`] returns `W'(r)/r`, so that the gradient is
//! `grad_factor(r) * r_ij` without a division by `r` in the caller.

use serde::{Deserialize, Serialize};

use crate::Real;

/// Which kernel function a case uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelKind {
    /// Wendland C2 (default).
    WendlandC2,
    /// Monaghan's cubic B-spline.
    CubicSpline,
}

/// A kernel of a given kind, smoothing length and dimension, with its constants precomputed.
#[derive(Clone, Copy, Debug)]
pub struct Kernel {
    kind: KernelKind,
    h: Real,
    inv_h: Real,
    /// `a_d`, the dimension-dependent normalisation.
    norm: Real,
}

impl Kernel {
    /// A kernel of `kind` with smoothing length `h` in `dim` dimensions (2 or 3).
    pub fn new(kind: KernelKind, h: Real, dim: usize) -> Self {
        use std::f64::consts::PI;
        let hd = (h as f64).powi(dim as i32);
        let norm = match (kind, dim) {
            (KernelKind::WendlandC2, 2) => 7.0 / (4.0 * PI * hd),
            (KernelKind::WendlandC2, _) => 21.0 / (16.0 * PI * hd),
            (KernelKind::CubicSpline, 2) => 10.0 / (7.0 * PI * hd),
            (KernelKind::CubicSpline, _) => 1.0 / (PI * hd),
        };
        Self {
            kind,
            h,
            inv_h: 1.0 / h,
            norm: norm as Real,
        }
    }

    /// Which kernel function this is.
    pub fn kind(&self) -> KernelKind {
        self.kind
    }

    /// `1 / h`, as the evaluation uses it.
    pub fn inv_h(&self) -> Real {
        self.inv_h
    }

    /// The normalisation `a_d` (`W(0)` for both kernels).
    pub fn norm(&self) -> Real {
        self.norm
    }

    /// Smoothing length `h`.
    pub fn h(&self) -> Real {
        self.h
    }

    /// Support radius `2h`.
    pub fn support(&self) -> Real {
        2.0 * self.h
    }

    /// `W(r)`; zero outside the support. The Wendland branch is branch-free (`max(1 - q/2, 0)`), so
    /// that loops over neighbour candidates, half of which lie outside, do not stall on mispredicted
    /// branches.
    #[inline(always)]
    pub fn w(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        match self.kind {
            KernelKind::WendlandC2 => self.w_wendland(r),
            KernelKind::CubicSpline => {
                if q >= 2.0 {
                    return 0.0;
                }
                if q < 1.0 {
                    self.norm * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
                } else {
                    let t = 2.0 - q;
                    self.norm * 0.25 * t * t * t
                }
            }
        }
    }

    /// `W'(r) / r` (negative inside the support, zero outside, branch-free for Wendland); multiply by
    /// `r_ij` for `grad_i W_ij`.
    #[inline(always)]
    pub fn grad_factor(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        let inv_h2 = self.inv_h * self.inv_h;
        match self.kind {
            KernelKind::WendlandC2 => self.grad_factor_wendland(r),
            KernelKind::CubicSpline => {
                if q >= 2.0 {
                    0.0
                } else if q < 1.0 {
                    // dW/dq = -3 q + 2.25 q^2
                    self.norm * (-3.0 + 2.25 * q) * inv_h2
                } else if q > 1e-12 {
                    let t = 2.0 - q;
                    -0.75 * self.norm * t * t / q * inv_h2
                } else {
                    0.0
                }
            }
        }
    }

    /// [`Kernel::w`] of the Wendland C2 kernel, for loops that have chosen the kind already (the same
    /// arithmetic, so the same bits).
    #[inline(always)]
    pub fn w_wendland(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        let t = (1.0 - 0.5 * q).max(0.0);
        let t2 = t * t;
        self.norm * t2 * t2 * (2.0 * q + 1.0)
    }

    /// [`Kernel::grad_factor`] of the Wendland C2 kernel (as [`Kernel::w_wendland`]):
    /// `dW/dq = -5 q (1 - q/2)^3`, so `W'(r)/r = -5 a_d (1 - q/2)^3 / h^2`.
    #[inline(always)]
    pub fn grad_factor_wendland(&self, r: Real) -> Real {
        let q = r * self.inv_h;
        let inv_h2 = self.inv_h * self.inv_h;
        let t = (1.0 - 0.5 * q).max(0.0);
        -5.0 * self.norm * t * t * t * inv_h2
    }

    /// Both `W(r)` and `W'(r)/r`, from one distance.
    #[inline(always)]
    pub fn w_and_grad(&self, r: Real) -> (Real, Real) {
        (self.w(r), self.grad_factor(r))
    }
}

/// Sum of `W(|x_i - x_j|)` over a full square (2D) or cubic (3D) lattice of spacing `dx` around a
/// particle `i`, itself included. `dx^d` times this is the kernel's discrete normalisation (ideally 1);
/// `rho0 / lattice_sum` is the particle mass that makes summation density give exactly `rho0` on the
/// initial lattice.
pub fn lattice_sum(kernel: &Kernel, dx: Real, dim: usize) -> f64 {
    let n = (kernel.support() / dx).ceil() as i32 + 1;
    let mut sum = 0.0f64;
    let nz = if dim == 3 { n } else { 0 };
    for i in -n..=n {
        for j in -n..=n {
            for k in -nz..=nz {
                let r = ((i * i + j * j + k * k) as f64).sqrt() * dx as f64;
                sum += kernel.w(r as Real) as f64;
            }
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Normalisation `sum_j V_j W_ij = 1` to 1e-3 on a lattice fine enough (h = 3 dx) for the sum to be a
    /// quadrature of the integral of W, in 2D and 3D: this checks `a_d`. At the cases' `h = 1.3 dx` the
    /// lattice sum is 1.0105 (2D) and at `1.2 dx` 1.0175 (3D), the kernel's discretisation error; the fluid
    /// solver takes particle masses from [`lattice_sum`] so that it does not bias the density.
    #[test]
    fn wendland_normalisation_on_lattice() {
        for (dim, hf) in [(2usize, 3.0f32), (3, 3.0)] {
            let dx = 0.01;
            let k = Kernel::new(KernelKind::WendlandC2, hf * dx, dim);
            let s = lattice_sum(&k, dx, dim) * (dx as f64).powi(dim as i32);
            assert!((s - 1.0).abs() < 1e-3, "dim {dim}: sum V W = {s}");
        }
    }

    #[test]
    fn cubic_normalisation_on_lattice() {
        for (dim, hf) in [(2usize, 3.0f32), (3, 3.0)] {
            let dx = 0.01;
            let k = Kernel::new(KernelKind::CubicSpline, hf * dx, dim);
            let s = lattice_sum(&k, dx, dim) * (dx as f64).powi(dim as i32);
            assert!((s - 1.0).abs() < 1e-3, "dim {dim}: sum V W = {s}");
        }
    }

    /// `grad_factor` is the derivative of `w`: compare against a central difference.
    #[test]
    fn gradient_is_derivative_of_kernel() {
        for kind in [KernelKind::WendlandC2, KernelKind::CubicSpline] {
            for dim in [2, 3] {
                let h = 0.013;
                let k = Kernel::new(kind, h, dim);
                for i in 1..40 {
                    let r = i as f64 * 0.05 * h as f64;
                    let e = 1e-4 * h as f64;
                    let num = (k.w((r + e) as f32) as f64 - k.w((r - e) as f32) as f64) / (2.0 * e);
                    let ana = k.grad_factor(r as f32) as f64 * r;
                    let scale = k.w(0.0) as f64 / h as f64;
                    assert!(
                        (num - ana).abs() < 2e-3 * scale,
                        "{kind:?} {dim}D r/h={}: {num} vs {ana}",
                        r / h as f64
                    );
                }
            }
        }
    }

    /// `grad_i W_ij = -grad_j W_ji`, for random pairs (the antisymmetry that makes pair forces conserve momentum).
    #[test]
    fn gradient_antisymmetry() {
        let k = Kernel::new(KernelKind::WendlandC2, 0.013, 3);
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as f32 / (1u64 << 31) as f32) * 0.03 - 0.015
        };
        for _ in 0..1000 {
            let xi = nalgebra::Vector3::new(rnd(), rnd(), rnd());
            let xj = nalgebra::Vector3::new(rnd(), rnd(), rnd());
            let rij = xi - xj;
            let rji = xj - xi;
            let gi = rij * k.grad_factor(rij.norm());
            let gj = rji * k.grad_factor(rji.norm());
            assert!(
                (gi + gj).norm() <= 1e-6 * gi.norm().max(1e-30),
                "{gi} vs {gj}"
            );
        }
    }

    #[test]
    fn kernel_vanishes_at_support() {
        let k = Kernel::new(KernelKind::WendlandC2, 0.01, 2);
        assert_eq!(k.w(0.02), 0.0);
        assert_eq!(k.grad_factor(0.0201), 0.0);
        assert!(k.w(0.0199) > 0.0);
    }
}
