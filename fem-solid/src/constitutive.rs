//! Constitutive laws in the first Piola-Kirchhoff form `P(F)` and their tangents `A = dP/dF`, on 3 x 3
//! matrices (plane strain in 2D: `F` holds 1 at (2, 2) and zeros beside it; only the in-plane entries
//! of `P` and `A` are used).

use crate::case::FemLaw;
use nalgebra::Matrix3;

/// Lame parameters and the law.
#[derive(Clone, Copy, Debug)]
pub struct Law {
    /// Which law.
    pub kind: FemLaw,
    /// `lambda`, Pa.
    pub lambda: f64,
    /// `mu`, Pa.
    pub mu: f64,
}

/// The tangent `A[i][J][k][L] = dP_iJ / dF_kL`, flattened as `(3 i + J) * 9 + 3 k + L`.
pub type Tangent = [f64; 81];

/// Polar rotation of `F` (`F = R S`, `S` symmetric positive definite for `det F > 0`). 2D: the rotation
/// in the x-y plane in closed form; 3D: from the SVD, with the reflection removed.
pub fn polar_rotation(f: &Matrix3<f64>, dim: usize) -> Matrix3<f64> {
    if dim == 2 {
        // the angle atan2(F_yx - F_xy, F_xx + F_yy), without the trigonometry
        let (y, x) = (f[(1, 0)] - f[(0, 1)], f[(0, 0)] + f[(1, 1)]);
        let r = x.hypot(y);
        let (c, s) = if r > 0.0 { (x / r, y / r) } else { (1.0, 0.0) };
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    } else {
        let svd = f.svd(true, true);
        let (mut u, v_t) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
        if (u * v_t).determinant() < 0.0 {
            // flip the column of the smallest singular value (nalgebra sorts them descending)
            let k = (0..3)
                .min_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]))
                .unwrap_or(2);
            for r in 0..3 {
                u[(r, k)] = -u[(r, k)];
            }
        }
        u * v_t
    }
}

impl Law {
    /// First Piola-Kirchhoff stress.
    pub fn stress(&self, f: &Matrix3<f64>, dim: usize) -> Matrix3<f64> {
        let (l, m) = (self.lambda, self.mu);
        match self.kind {
            FemLaw::SaintVenantKirchhoff => {
                let e = 0.5 * (f.transpose() * f - Matrix3::identity());
                let s = Matrix3::identity() * (l * e.trace()) + e * (2.0 * m);
                f * s
            }
            FemLaw::Corotated => {
                let r = polar_rotation(f, dim);
                let s = r.transpose() * f;
                (f - r) * (2.0 * m) + r * (l * (s.trace() - 3.0))
            }
        }
    }

    /// Stress and tangent. Saint Venant-Kirchhoff: analytic,
    /// `A_iJkL = delta_ik S_JL + lambda F_iJ F_kL + mu (B_ik delta_JL + F_iL F_kJ)`, `B = F F^T`.
    /// Corotated: central differences of `P` (step 1e-6 in each in-plane entry of `F`, truncation error
    /// about 1e-12 relative), the rotation's derivative included.
    pub fn stress_tangent(&self, f: &Matrix3<f64>, dim: usize) -> (Matrix3<f64>, Tangent) {
        let p = self.stress(f, dim);
        let mut a = [0.0; 81];
        match self.kind {
            FemLaw::SaintVenantKirchhoff => {
                let (l, m) = (self.lambda, self.mu);
                let e = 0.5 * (f.transpose() * f - Matrix3::identity());
                let s = Matrix3::identity() * (l * e.trace()) + e * (2.0 * m);
                let b = f * f.transpose();
                for i in 0..dim {
                    for jj in 0..dim {
                        for k in 0..dim {
                            for ll in 0..dim {
                                let mut v =
                                    l * f[(i, jj)] * f[(k, ll)] + m * f[(i, ll)] * f[(k, jj)];
                                if i == k {
                                    v += s[(jj, ll)];
                                }
                                if jj == ll {
                                    v += m * b[(i, k)];
                                }
                                a[(3 * i + jj) * 9 + 3 * k + ll] = v;
                            }
                        }
                    }
                }
            }
            FemLaw::Corotated => {
                let eps = 1e-6;
                for k in 0..dim {
                    for ll in 0..dim {
                        let mut fp = *f;
                        fp[(k, ll)] += eps;
                        let mut fm = *f;
                        fm[(k, ll)] -= eps;
                        let d = (self.stress(&fp, dim) - self.stress(&fm, dim)) / (2.0 * eps);
                        for i in 0..dim {
                            for jj in 0..dim {
                                a[(3 * i + jj) * 9 + 3 * k + ll] = d[(i, jj)];
                            }
                        }
                    }
                }
            }
        }
        (p, a)
    }
}

/// Cauchy stress `sigma = P F^T / det F`.
pub fn cauchy(p: &Matrix3<f64>, f: &Matrix3<f64>) -> Matrix3<f64> {
    p * f.transpose() / f.determinant()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_f() -> Matrix3<f64> {
        // a rotation of 0.4 rad times a stretch, in plane and in 3D
        let r = nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.4).into_inner();
        r * Matrix3::new(1.05, 0.02, 0.01, 0.02, 0.97, -0.03, 0.01, -0.03, 1.02)
    }

    /// Small strain: both laws reduce to Hooke's law, `P = lambda tr(eps) I + 2 mu eps`.
    #[test]
    fn small_strain_is_hooke() {
        let eps = Matrix3::new(1e-7, 3e-8, 0.0, 3e-8, -2e-7, 0.0, 0.0, 0.0, 0.0);
        let f = Matrix3::identity() + eps;
        for kind in [FemLaw::Corotated, FemLaw::SaintVenantKirchhoff] {
            let law = Law {
                kind,
                lambda: 2.0e7,
                mu: 4.0e6,
            };
            let p = law.stress(&f, 2);
            let hooke = Matrix3::identity() * (2.0e7 * eps.trace()) + eps * 8.0e6;
            assert!((p - hooke).norm() < 1e-6 * hooke.norm(), "{kind:?}");
        }
    }

    /// Frame indifference: `P(Q F) = Q P(F)` for a rotation Q.
    #[test]
    fn objectivity() {
        let q = nalgebra::Rotation3::from_euler_angles(0.7, 0.3, -1.1).into_inner();
        let f = sample_f();
        for kind in [FemLaw::Corotated, FemLaw::SaintVenantKirchhoff] {
            let law = Law {
                kind,
                lambda: 1.0,
                mu: 0.7,
            };
            let d = law.stress(&(q * f), 3) - q * law.stress(&f, 3);
            assert!(d.norm() < 1e-12, "{kind:?}");
        }
    }

    /// The Saint Venant-Kirchhoff analytic tangent against central differences of its stress (1e-7).
    #[test]
    fn svk_tangent_matches_differences() {
        let law = Law {
            kind: FemLaw::SaintVenantKirchhoff,
            lambda: 1.3,
            mu: 0.6,
        };
        let f = sample_f();
        let (_, a) = law.stress_tangent(&f, 3);
        let h = 1e-6;
        for k in 0..3 {
            for l in 0..3 {
                let mut fp = f;
                fp[(k, l)] += h;
                let mut fm = f;
                fm[(k, l)] -= h;
                let d = (law.stress(&fp, 3) - law.stress(&fm, 3)) / (2.0 * h);
                for i in 0..3 {
                    for j in 0..3 {
                        assert!((a[(3 * i + j) * 9 + 3 * k + l] - d[(i, j)]).abs() < 1e-7);
                    }
                }
            }
        }
    }

    /// The corotated law is hyperelastic (`psi = mu |F - R|^2 + lambda/2 tr(S - I)^2`), so its tangent
    /// is major-symmetric: `A_iJkL = A_kLiJ` (to the differences' accuracy).
    #[test]
    fn corotated_tangent_is_symmetric() {
        let law = Law {
            kind: FemLaw::Corotated,
            lambda: 1.3,
            mu: 0.6,
        };
        let (_, a) = law.stress_tangent(&sample_f(), 3);
        for x in 0..9 {
            for y in 0..9 {
                assert!((a[x * 9 + y] - a[y * 9 + x]).abs() < 1e-7);
            }
        }
    }
}
