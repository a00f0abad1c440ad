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
    (m.plane_strain_modulus() * thickness * thickness * k.powi(4) / (12.0 * m.density)).sqrt()
}

/// Static deflection magnitude of a cantilever under its own weight at `x` from the clamp:
/// `w(x) = q x^2 (6 L^2 - 4 L x + x^2) / (24 E' I)`, `q = rho g H`, `I = H^3 / 12`; at the tip
/// `q L^4 / (8 E' I)`. m.
pub fn gravity_deflection(m: &Material, g: f64, length: f64, thickness: f64, x: f64) -> f64 {
    let q = m.density * g * thickness;
    let i = thickness.powi(3) / 12.0;
    let l = length;
    q * x * x * (6.0 * l * l - 4.0 * l * x + x * x) / (24.0 * m.plane_strain_modulus() * i)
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
    q * x * x * (l - x) * (l - x) / (24.0 * m.plane_strain_modulus() * i)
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

#[cfg(test)]
mod tests {
    use super::*;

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
