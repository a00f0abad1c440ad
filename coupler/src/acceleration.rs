//! Fixed-point acceleration of an implicit coupling scheme: constant under-relaxation, Aitken dynamic
//! relaxation and IQN-ILS (interface quasi-Newton with an inverse Jacobian from a least-squares fit,
//! Degroote, Bathe & Vierendeels 2009), the least squares with faer.
//!
//! A window's coupling is the fixed point `x = H(x)` of the interface quantity `x` (the solid's state
//! in serial-implicit; the solid's state and the fluid's forces in parallel-implicit). Iteration `k`
//! used the input `x^k` and got back `H(x^k)`; the residual is `r^k = H(x^k) - x^k`. The accelerator
//! turns `(x^k, H(x^k))` into the next input `x^{k+1}`:
//!
//! * constant: `x^{k+1} = x^k + omega r^k`;
//! * Aitken: the same with `omega_k = -omega_{k-1} (r^{k-1} . (r^k - r^{k-1})) / |r^k - r^{k-1}|^2`,
//!   `omega_0` (the key `relaxation`) at the first iteration of every window (Kuettler & Wall 2008);
//! * IQN-ILS: columns `V = [r^k - r^{k-1}, ...]`, `W = [H(x^k) - H(x^{k-1}), ...]` of this window
//!   (newest first), then those of up to `reuse` past windows; `alpha = argmin |V alpha + r^k|`
//!   (Householder QR, faer), `x^{k+1} = H(x^k) + W alpha`. Before the fit, columns whose part
//!   orthogonal to the newer ones is below `filter` times their norm (|R_ii| < filter |v_i|, preCICE's
//!   QR2 filter) are dropped, with their `W` column. Without any column (the first iteration of the
//!   first window, or `reuse = 0`), constant relaxation with `omega_0`.
//!
//! Every dot product and the least squares see the components scaled by `weights` (one per component,
//! given each iteration): quantities of different units (positions, velocities, forces) then weigh
//! alike. The update itself is unscaled.

use std::collections::VecDeque;

use faer::prelude::*;
use serde::{Deserialize, Serialize};

/// Which acceleration, with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Constant under-relaxation `omega` (0 < omega <= 1).
    Constant {
        /// The relaxation factor.
        omega: f64,
    },
    /// Aitken dynamic relaxation, `omega0` at each window's first iteration.
    Aitken {
        /// The first iteration's factor.
        omega0: f64,
    },
    /// IQN-ILS.
    IqnIls {
        /// The relaxation of an iteration without columns.
        omega0: f64,
        /// Past windows whose columns are reused.
        reuse: usize,
        /// QR filter threshold (relative).
        filter: f64,
    },
}

/// One iteration's pair, kept for the next.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Last {
    #[serde(with = "bits")]
    residual: Vec<f64>,
    #[serde(with = "bits")]
    output: Vec<f64>,
}

/// A window's columns (newest first).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Columns {
    #[serde(with = "bits_cols")]
    v: Vec<Vec<f64>>,
    #[serde(with = "bits_cols")]
    w: Vec<Vec<f64>>,
}

/// The accelerator's memory: what a restart needs to continue bit-identically (serialisable, f64 as
/// their bits).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Accelerator {
    #[serde(skip, default = "default_method")]
    method: Method,
    /// The previous iteration of this window.
    last: Option<Last>,
    /// Aitken's current factor.
    omega: f64,
    /// This window's columns.
    current: Columns,
    /// Past windows' columns, newest first.
    past: VecDeque<Columns>,
    /// Columns dropped by the filter so far (for the report).
    pub filtered: u64,
}

fn default_method() -> Method {
    Method::Constant { omega: 1.0 }
}

impl Accelerator {
    /// A fresh accelerator.
    pub fn new(method: Method) -> Accelerator {
        let omega = match method {
            Method::Constant { omega } => omega,
            Method::Aitken { omega0 } | Method::IqnIls { omega0, .. } => omega0,
        };
        Accelerator {
            method,
            last: None,
            omega,
            current: Columns::default(),
            past: VecDeque::new(),
            filtered: 0,
        }
    }

    /// Restores a serialised accelerator (from [`Accelerator::to_json`]) for `method`.
    pub fn from_json(method: Method, v: &serde_json::Value) -> Result<Accelerator, String> {
        let mut a: Accelerator =
            serde_json::from_value(v.clone()).map_err(|e| format!("acceleration state: {e}"))?;
        a.method = method;
        Ok(a)
    }

    /// The state as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// A new window: forget this window's iterations; its IQN columns join the reusable past ones.
    pub fn begin_window(&mut self) {
        self.last = None;
        let cols = std::mem::take(&mut self.current);
        if let Method::IqnIls { reuse, .. } = self.method {
            if reuse > 0 && !cols.v.is_empty() {
                self.past.push_front(cols);
            }
            self.past.truncate(reuse);
        }
        if let Method::Aitken { omega0 } = self.method {
            self.omega = omega0;
        }
    }

    /// Iteration `k` used `input` and got `output = H(input)`: the next input. `weights` scale each
    /// component in the dot products and the least squares (all lengths equal).
    pub fn next_input(&mut self, input: &[f64], output: &[f64], weights: &[f64]) -> Vec<f64> {
        assert_eq!(input.len(), output.len());
        assert_eq!(input.len(), weights.len());
        let r: Vec<f64> = output.iter().zip(input).map(|(o, i)| o - i).collect();
        let next = match self.method {
            Method::Constant { omega } => relax(input, &r, omega),
            Method::Aitken { omega0 } => {
                if let Some(last) = &self.last {
                    let dr: Vec<f64> = r.iter().zip(&last.residual).map(|(a, b)| a - b).collect();
                    let num = wdot(&last.residual, &dr, weights);
                    let den = wdot(&dr, &dr, weights);
                    if den > 0.0 {
                        self.omega = -self.omega * num / den;
                    }
                } else {
                    self.omega = omega0;
                }
                relax(input, &r, self.omega)
            }
            Method::IqnIls { omega0, filter, .. } => {
                if let Some(last) = &self.last {
                    let dv: Vec<f64> = r.iter().zip(&last.residual).map(|(a, b)| a - b).collect();
                    let dw: Vec<f64> = output
                        .iter()
                        .zip(&last.output)
                        .map(|(a, b)| a - b)
                        .collect();
                    if wdot(&dv, &dv, weights) > 0.0 {
                        self.current.v.insert(0, dv);
                        self.current.w.insert(0, dw);
                    }
                }
                let (v, w) = self.columns(filter, weights);
                if v.is_empty() {
                    relax(input, &r, omega0)
                } else {
                    let alpha = least_squares(&v, &r, weights);
                    let mut x = output.to_vec();
                    for (c, a) in w.iter().zip(&alpha) {
                        for (xi, wi) in x.iter_mut().zip(c.iter()) {
                            *xi += a * wi;
                        }
                    }
                    x
                }
            }
        };
        self.last = Some(Last {
            residual: r,
            output: output.to_vec(),
        });
        next
    }

    /// This window's columns then the past windows', newest first, with the QR filter applied to this
    /// window's (dropped ones are forgotten) and to the past ones (skipped for this fit only).
    fn columns(&mut self, filter: f64, weights: &[f64]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        loop {
            let mut v: Vec<&Vec<f64>> = self.current.v.iter().collect();
            let mut w: Vec<&Vec<f64>> = self.current.w.iter().collect();
            let own = v.len();
            for p in &self.past {
                v.extend(p.v.iter());
                w.extend(p.w.iter());
            }
            if v.is_empty() {
                return (Vec::new(), Vec::new());
            }
            match first_dependent(&v, filter, weights) {
                None => {
                    return (
                        v.into_iter().cloned().collect(),
                        w.into_iter().cloned().collect(),
                    )
                }
                Some(j) if j < own => {
                    self.current.v.remove(j);
                    self.current.w.remove(j);
                    self.filtered += 1;
                }
                Some(j) => {
                    // a past column: keep the window's memory, drop it from this fit only
                    v.remove(j);
                    w.remove(j);
                    self.filtered += 1;
                    // the rest may still hold dependent ones: filter the reduced set once more
                    let mut vv: Vec<Vec<f64>> = v.into_iter().cloned().collect();
                    let mut ww: Vec<Vec<f64>> = w.into_iter().cloned().collect();
                    while let Some(k) =
                        first_dependent(&vv.iter().collect::<Vec<_>>(), filter, weights)
                    {
                        vv.remove(k);
                        ww.remove(k);
                        self.filtered += 1;
                    }
                    return (vv, ww);
                }
            }
        }
    }
}

fn relax(input: &[f64], r: &[f64], omega: f64) -> Vec<f64> {
    input.iter().zip(r).map(|(x, r)| x + omega * r).collect()
}

/// `sum (w_i a_i) (w_i b_i)`.
pub fn wdot(a: &[f64], b: &[f64], w: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .zip(w)
        .map(|((a, b), w)| (w * a) * (w * b))
        .sum()
}

/// The scaled matrix of `cols` (one column each).
fn scaled(cols: &[&Vec<f64>], weights: &[f64]) -> Mat<f64> {
    Mat::from_fn(weights.len(), cols.len(), |i, j| weights[i] * cols[j][i])
}

/// The first column (in order) whose |R_jj| is below `filter` times its norm, from a QR of the scaled
/// columns (faer, Householder).
fn first_dependent(cols: &[&Vec<f64>], filter: f64, weights: &[f64]) -> Option<usize> {
    let a = scaled(cols, weights);
    let qr = a.qr();
    let r = qr.thin_R();
    (0..cols.len()).find(|&j| {
        let norm = a.col(j).norm_l2();
        !(r[(j, j)].abs() >= filter * norm && norm > 0.0)
    })
}

/// `alpha = argmin |V alpha + r|` in the scaled norm (faer's QR least squares).
fn least_squares(v: &[Vec<f64>], r: &[f64], weights: &[f64]) -> Vec<f64> {
    let cols: Vec<&Vec<f64>> = v.iter().collect();
    let a = scaled(&cols, weights);
    let b = Mat::from_fn(r.len(), 1, |i, _| -weights[i] * r[i]);
    let x = a.qr().solve_lstsq(&b);
    (0..v.len()).map(|j| x[(j, 0)]).collect()
}

/// f64 vectors as their bits (exact round trip through JSON).
mod bits {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        v.iter()
            .map(|x| x.to_bits())
            .collect::<Vec<u64>>()
            .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<u64>::deserialize(d)?
            .into_iter()
            .map(f64::from_bits)
            .collect())
    }
}

mod bits_cols {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
        v.iter()
            .map(|c| c.iter().map(|x| x.to_bits()).collect::<Vec<u64>>())
            .collect::<Vec<_>>()
            .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
        Ok(Vec::<Vec<u64>>::deserialize(d)?
            .into_iter()
            .map(|c| c.into_iter().map(f64::from_bits).collect())
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The affine map `H(x) = A x + b` of size `n` with `A = a I + s (a skew-free perturbation)`.
    struct Affine {
        a: Vec<Vec<f64>>,
        b: Vec<f64>,
    }

    impl Affine {
        fn h(&self, x: &[f64]) -> Vec<f64> {
            self.a
                .iter()
                .zip(&self.b)
                .map(|(row, b)| row.iter().zip(x).map(|(a, x)| a * x).sum::<f64>() + b)
                .collect()
        }
    }

    /// Iterates from `x0` until `|x - x*| <= tol |x*|`; the number of evaluations of H it took.
    fn solve(acc: &mut Accelerator, p: &Affine, x0: &[f64], exact: &[f64], tol: f64) -> usize {
        let ones = vec![1.0; x0.len()];
        let mut x = x0.to_vec();
        let norm = exact.iter().map(|v| v * v).sum::<f64>().sqrt();
        for k in 1..=200 {
            let out = p.h(&x);
            x = acc.next_input(&x, &out, &ones);
            let err = x
                .iter()
                .zip(exact)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            if err <= tol * norm {
                return k;
            }
        }
        usize::MAX
    }

    /// A 6 x 6 problem whose plain iteration diverges (eigenvalues of A from -2.5 to 0.6), with the
    /// solution chosen first: `b = (I - A) x*`.
    fn problem() -> (Affine, Vec<f64>) {
        let n = 6;
        let eig = [-2.5, -1.2, -0.4, 0.1, 0.35, 0.6];
        // A = Q diag(eig) Q^T with Q the normalised 6 x 6 DCT-II basis (orthogonal).
        let q = |i: usize, k: usize| {
            let c = if k == 0 {
                (1.0 / n as f64).sqrt()
            } else {
                (2.0 / n as f64).sqrt()
            };
            c * (std::f64::consts::PI * (i as f64 + 0.5) * k as f64 / n as f64).cos()
        };
        let a: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).map(|k| q(i, k) * eig[k] * q(j, k)).sum())
                    .collect()
            })
            .collect();
        let exact: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * i as f64).collect();
        let b = (0..n)
            .map(|i| exact[i] - (0..n).map(|j| a[i][j] * exact[j]).sum::<f64>())
            .collect();
        (Affine { a, b }, exact)
    }

    /// IQN-ILS on an affine map of size n is a Krylov method (equivalent to GMRES, Haelterman et al.
    /// 2009): it finds the exact fixed point after at most n + 1 evaluations; here 6 + 1 = 7, to 1e-10.
    #[test]
    fn iqn_ils_solves_an_affine_problem_in_n_plus_one_iterations() {
        let (p, exact) = problem();
        let mut acc = Accelerator::new(Method::IqnIls {
            omega0: 0.1,
            reuse: 0,
            filter: 1e-12,
        });
        let k = solve(&mut acc, &p, &[0.0; 6], &exact, 1e-10);
        assert!(k <= 7, "IQN-ILS took {k} evaluations (bound n + 1 = 7)");
        // and the plain iteration diverges (spectral radius 2.5), so the acceleration did the work
        let mut plain = Accelerator::new(Method::Constant { omega: 1.0 });
        assert_eq!(solve(&mut plain, &p, &[0.0; 6], &exact, 1e-10), usize::MAX);
    }

    /// Reusing the previous window: the same map with another right-hand side (a new window of the
    /// same linear problem) is solved in 2 evaluations, since the columns already span the Jacobian.
    #[test]
    fn iqn_ils_reuses_past_windows() {
        let (mut p, _) = problem();
        let mut acc = Accelerator::new(Method::IqnIls {
            omega0: 0.1,
            reuse: 2,
            filter: 1e-12,
        });
        let exact1: Vec<f64> = (0..6).map(|i| 1.0 + 0.5 * i as f64).collect();
        let k1 = solve(&mut acc, &p, &[0.0; 6], &exact1, 1e-10);
        assert!(k1 <= 7, "{k1}");
        // window 2: x* shifted; b = (I - A) x*
        let exact2: Vec<f64> = (0..6).map(|i| 2.0 - 0.25 * i as f64).collect();
        p.b = (0..6)
            .map(|i| exact2[i] - (0..6).map(|j| p.a[i][j] * exact2[j]).sum::<f64>())
            .collect();
        acc.begin_window();
        let k2 = solve(&mut acc, &p, &exact1, &exact2, 1e-9);
        assert!(
            k2 <= 2,
            "with the past window's columns: {k2} evaluations (expected <= 2)"
        );
    }

    /// Aitken on `H(x) = a x + b` (componentwise, a = -3: the plain iteration diverges): its secant
    /// factor after the first iteration is the exact `1 / (1 - a)`, so the second update lands on the
    /// fixed point x* = b / (1 - a).
    #[test]
    fn aitken_solves_a_scalar_linear_problem_in_two_iterations() {
        let a = -3.0;
        let exact = vec![0.5, -1.0, 2.0];
        let p = Affine {
            a: (0..3)
                .map(|i| (0..3).map(|j| if i == j { a } else { 0.0 }).collect())
                .collect(),
            b: exact.iter().map(|x| x * (1.0 - a)).collect(),
        };
        let mut acc = Accelerator::new(Method::Aitken { omega0: 0.1 });
        let k = solve(&mut acc, &p, &[0.0; 3], &exact, 1e-12);
        assert_eq!(k, 2, "Aitken took {k} evaluations");
        assert!(
            (acc.omega - 1.0 / (1.0 - a)).abs() < 1e-12,
            "omega {}",
            acc.omega
        );
    }

    /// Constant relaxation on `H(x) = a x + b`: the error contracts by |1 - omega (1 - a)| per
    /// iteration exactly (0.1 at a = -0.5, omega = 0.6), so from x = 0 a relative error of 2e-8 takes
    /// ceil(ln 2e-8 / ln 0.1) = 8 iterations.
    #[test]
    fn constant_relaxation_contracts_at_the_analytic_rate() {
        let a: f64 = -0.5;
        let omega: f64 = 0.6;
        let factor: f64 = (1.0 - omega * (1.0 - a)).abs(); // 0.1
        let exact = vec![1.0, 2.0];
        let p = Affine {
            a: vec![vec![a, 0.0], vec![0.0, a]],
            b: exact.iter().map(|x| x * (1.0 - a)).collect(),
        };
        let mut acc = Accelerator::new(Method::Constant { omega });
        let tol = 2e-8;
        let k = solve(&mut acc, &p, &[0.0; 2], &exact, tol);
        // |e_k| = factor^k |e_0| and |e_0| = |x*|
        let expected = (tol.ln() / factor.ln()).ceil() as usize;
        assert_eq!(expected, 8);
        assert_eq!(k, expected, "factor {factor}");
    }

    /// The QR filter drops a column that repeats a direction (here an exact copy) and the fit stays
    /// finite; the state survives a JSON round trip bit for bit.
    #[test]
    fn filter_and_round_trip() {
        let mut acc = Accelerator::new(Method::IqnIls {
            omega0: 0.5,
            reuse: 1,
            filter: 1e-6,
        });
        let w = [1.0, 1.0, 1.0];
        // H(x) = 0.5 x + (1, 1, 1): residual differences along one direction only
        let h = |x: &[f64]| x.iter().map(|v| 0.5 * v + 1.0).collect::<Vec<f64>>();
        let mut x = vec![0.0, 0.0, 0.0];
        for _ in 0..3 {
            let out = h(&x);
            x = acc.next_input(&x, &out, &w);
            assert!(x.iter().all(|v| v.is_finite()));
        }
        // the fixed point (2, 2, 2) is reached: the direction is the only one needed
        for v in &x {
            assert!((v - 2.0).abs() < 1e-12, "{x:?}");
        }
        // the third iteration's column (r = 0 - r_1, along (1, 1, 1) again) was dependent
        assert_eq!(acc.filtered, 1);
        let json = acc.to_json();
        let back = Accelerator::from_json(acc.method(), &json).unwrap();
        assert_eq!(json, back.to_json());
    }
}
