//! Reference data (experiments, analytic curves, other codes) and the error of a probe against it.
//!
//! A reference file is CSV: `#` lines giving its source, one header line naming the columns, then rows.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// How a case names reference data for one probe (`[[...probes.references]]`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// CSV file, relative to the case file.
    pub file: String,
    /// Legend label in the plot (default: the file name).
    pub label: Option<String>,
    /// Column holding time (default: the first).
    pub time_column: Option<String>,
    /// Column holding the value (default: the second).
    pub value_column: Option<String>,
    /// Factor from the file's time unit to seconds (default 1).
    pub time_scale: Option<f64>,
    /// Factor from the file's value unit to the probe's SI unit (default 1).
    pub value_scale: Option<f64>,
    /// `[t0, t1]` in the file's own time unit: only these points enter the error (default: all).
    pub compare_range: Option<Vec<f64>>,
    /// Whether `summary.json` carries the error against this reference (default true); `false` plots it
    /// only (another code's result, say).
    pub errors: Option<bool>,
}

/// A loaded reference series in SI units.
#[derive(Clone, Debug)]
pub struct ReferenceSeries {
    /// Legend label.
    pub label: String,
    /// The `#` source lines of the file.
    pub source: Vec<String>,
    /// Times, s.
    pub t: Vec<f64>,
    /// Values, SI.
    pub v: Vec<f64>,
    /// Which points enter the error.
    pub compared: Vec<bool>,
}

/// Errors of a simulated series against a reference, at the reference's points.
#[derive(Clone, Debug, Serialize, Default)]
pub struct ErrorStats {
    /// The reference's label.
    pub reference: String,
    /// Points compared.
    pub points: usize,
    /// Reference points in the compare range that the simulation did not reach (not compared).
    pub points_not_reached: usize,
    /// Reference points where the simulated value is NaN (an elevation probe on a dry line): not
    /// compared.
    pub points_undefined: usize,
    /// Largest `|sim - ref|`, SI.
    pub max_abs_error: f64,
    /// RMS of `sim - ref`, SI.
    pub rms_abs_error: f64,
    /// Largest `|sim - ref| / |ref|`.
    pub max_rel_error: f64,
    /// RMS of `(sim - ref) / ref`.
    pub rms_rel_error: f64,
    /// Mean of `(sim - ref) / ref` (positive: the simulation is above/ahead).
    pub mean_signed_rel_error: f64,
    /// The simulation's largest `|value|` over the compared span (the reference's first to last
    /// compared time), SI, and when.
    pub peak: [f64; 2],
    /// The reference's largest `|value|` among the compared points, SI, and when.
    pub reference_peak: [f64; 2],
    /// `|peak| - |reference peak|`, SI.
    pub peak_error: f64,
    /// `(t, ref, sim)` of each compared point.
    pub samples: Vec<[f64; 3]>,
}

impl ReferenceSeries {
    /// Loads a reference as `spec` says; `case_dir` anchors relative paths.
    pub fn load(spec: &ReferenceSpec, case_dir: &Path) -> Result<Self, String> {
        let path = case_dir.join(&spec.file);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read reference file {}: {e}", path.display()))?;
        let mut source = Vec::new();
        let mut header: Option<Vec<String>> = None;
        let mut rows: Vec<Vec<f64>> = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            if let Some(c) = line.strip_prefix('#') {
                source.push(c.trim().to_string());
                continue;
            }
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if header.is_none() {
                header = Some(cells.iter().map(|s| s.to_string()).collect());
                continue;
            }
            let row: Result<Vec<f64>, _> = cells.iter().map(|c| c.parse::<f64>()).collect();
            rows.push(
                row.map_err(|_| format!("{}:{}: not a row of numbers", path.display(), n + 1))?,
            );
        }
        let header = header.ok_or_else(|| format!("{}: no header line", path.display()))?;
        let col = |name: &Option<String>, default: usize| -> Result<usize, String> {
            match name {
                None => Ok(default),
                Some(n) => header.iter().position(|h| h == n).ok_or_else(|| {
                    format!(
                        "{}: no column `{n}` (columns: {})",
                        path.display(),
                        header.join(", ")
                    )
                }),
            }
        };
        let (ct, cv) = (col(&spec.time_column, 0)?, col(&spec.value_column, 1)?);
        let ts = spec.time_scale.unwrap_or(1.0);
        let vs = spec.value_scale.unwrap_or(1.0);
        let range = spec.compare_range.clone().unwrap_or_default();
        let mut out = Self {
            label: spec.label.clone().unwrap_or_else(|| spec.file.clone()),
            source,
            t: Vec::new(),
            v: Vec::new(),
            compared: Vec::new(),
        };
        for r in &rows {
            let (t, v) = (
                *r.get(ct).ok_or("short row")?,
                *r.get(cv).ok_or("short row")?,
            );
            let inside = range.len() != 2 || (t >= range[0] - 1e-12 && t <= range[1] + 1e-12);
            out.t.push(t * ts);
            out.v.push(v * vs);
            out.compared.push(inside);
        }
        Ok(out)
    }

    /// The error of the simulated series `(sim_t, sim_v)` (times increasing) at this reference's points,
    /// the simulation linearly interpolated.
    pub fn errors(&self, sim_t: &[f64], sim_v: &[f64]) -> ErrorStats {
        let mut st = ErrorStats {
            reference: self.label.clone(),
            ..Default::default()
        };
        let (mut sum2, mut sumr2, mut sumr, mut nrel) = (0.0, 0.0, 0.0, 0usize);
        for k in 0..self.t.len() {
            if !self.compared[k] {
                continue;
            }
            let Some(sim) = interpolate(sim_t, sim_v, self.t[k]) else {
                st.points_not_reached += 1;
                continue;
            };
            if sim.is_nan() {
                st.points_undefined += 1;
                continue;
            }
            let e = sim - self.v[k];
            st.points += 1;
            st.max_abs_error = st.max_abs_error.max(e.abs());
            sum2 += e * e;
            if self.v[k].abs() > 1e-300 {
                let r = e / self.v[k].abs();
                st.max_rel_error = st.max_rel_error.max(r.abs());
                sumr2 += r * r;
                sumr += r;
                nrel += 1;
            }
            st.samples.push([self.t[k], self.v[k], sim]);
        }
        if st.points > 0 {
            st.rms_abs_error = (sum2 / st.points as f64).sqrt();
            let (t0, t1) = (st.samples[0][0], st.samples[st.points - 1][0]);
            for s in &st.samples {
                if s[1].abs() > st.reference_peak[0].abs() {
                    st.reference_peak = [s[1], s[0]];
                }
            }
            for (t, v) in sim_t.iter().zip(sim_v) {
                // NaN (a dry elevation probe) never compares greater.
                if *t >= t0 - 1e-12 && *t <= t1 + 1e-12 && v.abs() > st.peak[0].abs() {
                    st.peak = [*v, *t];
                }
            }
            st.peak_error = st.peak[0].abs() - st.reference_peak[0].abs();
        }
        if nrel > 0 {
            st.rms_rel_error = (sumr2 / nrel as f64).sqrt();
            st.mean_signed_rel_error = sumr / nrel as f64;
        }
        st
    }
}

/// Linear interpolation of `(t, v)` at `x`; `None` outside `[t_first, t_last]`. A sample at `x` (to
/// round-off) is returned as it is.
pub fn interpolate(t: &[f64], v: &[f64], x: f64) -> Option<f64> {
    if t.is_empty() || x < t[0] - 1e-12 || x > t[t.len() - 1] + 1e-12 {
        return None;
    }
    let k = t.partition_point(|&ti| ti < x);
    if k == 0 {
        return Some(v[0]);
    }
    if k >= t.len() {
        return Some(v[t.len() - 1]);
    }
    if (t[k] - x).abs() <= 1e-12 * x.abs().max(1e-12) {
        return Some(v[k]);
    }
    let (t0, t1) = (t[k - 1], t[k]);
    let w = if t1 > t0 { (x - t0) / (t1 - t0) } else { 1.0 };
    Some(v[k - 1] + w * (v[k] - v[k - 1]))
}

/// The errors of `(t, v)` against each of `refs` whose spec asks for errors (`errors`, default true);
/// `specs[k]` is the spec `refs[k]` was loaded from.
pub fn errors_against(
    specs: &[ReferenceSpec],
    refs: &[ReferenceSeries],
    t: &[f64],
    v: &[f64],
) -> Vec<ErrorStats> {
    specs
        .iter()
        .zip(refs)
        .filter(|(s, _)| s.errors.unwrap_or(true))
        .map(|(_, r)| r.errors(t, v))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_of_a_shifted_series() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("r.csv"), "# src\nT,Z\n0,1\n1,2\n2,3\n").unwrap();
        let spec = ReferenceSpec {
            file: "r.csv".into(),
            label: None,
            time_column: None,
            value_column: Some("Z".into()),
            time_scale: Some(2.0),
            value_scale: Some(10.0),
            compare_range: Some(vec![0.5, 2.0]),
            errors: None,
        };
        let r = ReferenceSeries::load(&spec, dir.path()).unwrap();
        assert_eq!(r.t, vec![0.0, 2.0, 4.0]);
        assert_eq!(r.source, vec!["src"]);
        // simulation 10% above everywhere
        let st = r.errors(&[0.0, 4.0], &[11.0, 33.0]);
        assert_eq!(st.points, 2);
        assert!((st.max_rel_error - 0.1).abs() < 1e-12);
        assert!((st.rms_rel_error - 0.1).abs() < 1e-12);
        assert!((st.max_abs_error - 3.0).abs() < 1e-12);
        // peaks over the compared span [2, 4]: reference 30 at t = 4, simulation 33 at t = 4
        assert_eq!(st.reference_peak, [30.0, 4.0]);
        assert_eq!(st.peak, [33.0, 4.0]);
        assert!((st.peak_error - 3.0).abs() < 1e-12);
    }

    #[test]
    fn undefined_simulated_values_are_left_out() {
        // An elevation probe reads NaN while its line is dry: those points are counted, not compared,
        // and the statistics of the others stay finite.
        let r = ReferenceSeries {
            label: "r".into(),
            source: vec![],
            t: vec![0.0, 1.0, 2.0, 3.0],
            v: vec![0.0, 1.0, 2.0, 4.0],
            compared: vec![true; 4],
        };
        let st = r.errors(&[0.0, 1.0, 2.0, 3.0], &[f64::NAN, f64::NAN, 2.2, 4.4]);
        assert_eq!((st.points, st.points_undefined), (2, 2));
        assert!((st.max_rel_error - 0.1).abs() < 1e-12);
        assert!((st.rms_abs_error - ((0.04 + 0.16) / 2.0f64).sqrt()).abs() < 1e-12);
        assert_eq!(st.peak, [4.4, 3.0]);
    }
}
