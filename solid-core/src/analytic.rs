//! Euler-Bernoulli references for a cantilever plate in plane strain (`E' = E/(1 - nu^2)`), and the
//! measurement of period and amplitude from a probe series.

use serde::Serialize;

use crate::material::Material;

/// First-mode shape of a clamped-free beam (Gray, Monaghan & Swift 2001):
/// `f(x) = M (cos kx - cosh kx) - N (sin kx - sinh kx)`, `M = sin kL + sinh kL`, `N = cos kL + cosh kL`,
/// `x` from the clamp, `k = k_l / L`.
pub fn mode_shape(x: f64, length: f64, k_l: f64) -> f64 {
    let k = k_l / length;
    let (m, n) = (k_l.sin() + k_l.sinh(), k_l.cos() + k_l.cosh());
    m * ((k * x).cos() - (k * x).cosh()) - n * ((k * x).sin() - (k * x).sinh())
}

/// Angular frequency of the first mode, `omega^2 = E' H^2 k^4 / (12 rho)`, `k = 1.875 / L`, rad/s.
pub fn first_mode_omega(m: &Material, length: f64, thickness: f64) -> f64 {
    let k = crate::case::defaults::K_L / length;
    (m.beam_modulus() * thickness * thickness * k.powi(4) / (12.0 * m.density)).sqrt()
}

/// Static deflection magnitude of a cantilever under its own weight at `x` from the clamp:
/// `w(x) = q x^2 (6 L^2 - 4 L x + x^2) / (24 E' I)`, `q = rho g H`, `I = H^3 / 12`; at the tip
/// `q L^4 / (8 E' I)`. m.
pub fn gravity_deflection(m: &Material, g: f64, length: f64, thickness: f64, x: f64) -> f64 {
    let q = m.density * g * thickness;
    let i = thickness.powi(3) / 12.0;
    let l = length;
    q * x * x * (6.0 * l * l - 4.0 * l * x + x * x) / (24.0 * m.beam_modulus() * i)
}

/// Static deflection magnitude of a plate clamped at both ends, span `length`, under its own weight, at
/// `x` from one clamp: `w(x) = q x^2 (L - x)^2 / (24 E' I)`, `q = rho g H`, `I = H^3 / 12`;
/// `q L^4 / (384 E' I)` at mid-span. m.
pub fn clamped_gravity_deflection(
    m: &Material,
    g: f64,
    length: f64,
    thickness: f64,
    x: f64,
) -> f64 {
    let q = m.density * g * thickness;
    let i = thickness.powi(3) / 12.0;
    let l = length;
    q * x * x * (l - x) * (l - x) / (24.0 * m.beam_modulus() * i)
}

/// Period and first amplitude of an oscillating series that starts at zero.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Oscillation {
    /// Mean period between successive upward (or downward, following the first motion) zero crossings
    /// (linear interpolation); 0 if fewer than two crossings.
    pub period: f64,
    /// Full periods measured.
    pub periods_measured: usize,
    /// Largest `|value|` before the first zero crossing after the start (the first peak).
    pub first_amplitude: f64,
    /// Time of that peak, s.
    pub first_peak_time: f64,
}

/// Measures [`Oscillation`] of `(t, v)`.
pub fn measure_oscillation(t: &[f64], v: &[f64]) -> Oscillation {
    let mut out = Oscillation::default();
    let n = t.len().min(v.len());
    if n < 3 {
        return out;
    }
    // Sign of the first motion.
    let Some(s0) = v.iter().find(|x| x.abs() > 0.0).map(|x| x.signum()) else {
        return out;
    };
    // Crossings from the -s0 side to the s0 side (same phase as the start), and the first sign change.
    let mut crossings = Vec::new();
    let mut first_change = None;
    for k in 1..n {
        let (a, b) = (v[k - 1] * s0, v[k] * s0);
        if a > 0.0 && b <= 0.0 && first_change.is_none() {
            first_change = Some(k);
        }
        if a < 0.0 && b >= 0.0 {
            let w = a / (a - b);
            crossings.push(t[k - 1] + w * (t[k] - t[k - 1]));
        }
    }
    let end = first_change.unwrap_or(n);
    for k in 0..end {
        if v[k].abs() > out.first_amplitude {
            out.first_amplitude = v[k].abs();
            out.first_peak_time = t[k];
        }
    }
    // The start (t = 0, value 0, moving with s0) counts as the first same-phase crossing.
    let mut marks = vec![t[0]];
    marks.extend(crossings);
    if marks.len() >= 2 {
        out.periods_measured = marks.len() - 1;
        out.period = (marks[marks.len() - 1] - marks[0]) / out.periods_measured as f64;
    }
    out
}

/// Statistics of a periodic series over `t >= from`, as benchmarks publish them.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Periodic {
    /// `(max + min) / 2`.
    pub mean: f64,
    /// `(max - min) / 2`.
    pub amplitude: f64,
    /// Full periods between the first and last up-crossing of the mean, over their time, Hz (0 with
    /// fewer than two crossings).
    pub frequency: f64,
    /// Full periods measured.
    pub periods_measured: usize,
}

/// Measures [`Periodic`] of `(t, v)` over `t >= from`: the midpoint and half-range of the extremes, and
/// the up-crossings of the mean (linear interpolation).
pub fn measure_periodic(t: &[f64], v: &[f64], from: f64) -> Periodic {
    let sel: Vec<(f64, f64)> = t
        .iter()
        .zip(v)
        .filter(|(t, _)| **t >= from)
        .map(|(t, v)| (*t, *v))
        .collect();
    if sel.len() < 2 {
        return Periodic::default();
    }
    let mx = sel.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
    let mn = sel.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
    let mean = 0.5 * (mx + mn);
    let ups: Vec<f64> = sel
        .windows(2)
        .filter(|w| w[0].1 < mean && w[1].1 >= mean)
        .map(|w| w[0].0 + (mean - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0))
        .collect();
    let (frequency, periods) = if ups.len() >= 2 {
        let n = ups.len() - 1;
        (n as f64 / (ups[n] - ups[0]), n)
    } else {
        (0.0, 0)
    };
    Periodic {
        mean,
        amplitude: 0.5 * (mx - mn),
        frequency,
        periods_measured: periods,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `m + a sin(2 pi f t)` sampled finely gives its mean, amplitude and frequency back (the sampled
    /// extremes lie within `(2 pi f dt)^2 / 2` of the true ones).
    #[test]
    fn periodic_statistics_of_a_sine() {
        let (m, a, f) = (-0.06, 0.065, 1.1);
        let t: Vec<f64> = (0..4000).map(|k| k as f64 * 1e-3).collect();
        let v: Vec<f64> = t
            .iter()
            .map(|t| m + a * (2.0 * std::f64::consts::PI * f * t).sin())
            .collect();
        let p = measure_periodic(&t, &v, 0.5);
        let e = (2.0 * std::f64::consts::PI * f * 1e-3).powi(2) / 2.0;
        assert!((p.mean - m).abs() < e * a, "{p:?}");
        assert!((p.amplitude / a - 1.0).abs() < e, "{p:?}");
        assert!((p.frequency / f - 1.0).abs() < 1e-5, "{p:?}");
        assert_eq!(p.periods_measured, 3);
    }

    /// The reference README's numbers: omega = 24.73 rad/s, period 0.254 s for the Gray et al. plate,
    /// and the mode shape's clamped end `f(0) = f'(0) = 0`.
    #[test]
    fn plate_frequency_and_mode() {
        let m = Material::from_e_nu(1000.0, 2.0e6, 0.3975);
        let w = first_mode_omega(&m, 0.2, 0.02);
        assert!((w - 24.73).abs() < 0.01, "omega {w}");
        assert!((2.0 * std::f64::consts::PI / w - 0.254).abs() < 0.001);
        assert!(mode_shape(0.0, 0.2, 1.875).abs() < 1e-12);
        assert!(mode_shape(1e-6, 0.2, 1.875).abs() < 1e-9);
    }

    /// A sampled sine gives its period and amplitude back (the sampled peak lies within
    /// `A (1 - cos(omega dt / 2)) = 1.5e-6` m of the true one at `dt = 1 ms`).
    #[test]
    fn measures_a_sine() {
        let t: Vec<f64> = (0..3000).map(|k| k as f64 * 1e-3).collect();
        let v: Vec<f64> = t.iter().map(|t| -0.02 * (24.73 * t).sin()).collect();
        let o = measure_oscillation(&t, &v);
        assert!(
            (o.period - 2.0 * std::f64::consts::PI / 24.73).abs() < 1e-5,
            "{o:?}"
        );
        assert!((o.first_amplitude - 0.02).abs() < 2e-6, "{o:?}");
        assert_eq!(o.periods_measured, 11);
    }
}
