//! The coupled case as the coupler sees it: the shared header and `[coupling]`; the participants'
//! sections (`[fluid]`, `[solid]`, and the fakes' `[fake_solid]`, `[fake_fluid]`) are opaque here and
//! checked by the participants themselves (`<exe> check CASE --participant`).

use std::path::{Path, PathBuf};

use coupler::Scheme;
use serde::de::IgnoredAny;
use serde::Deserialize;
use sph_core::case::{check_header, CaseError};

/// Default `[coupling].timeout`, s.
pub const DEFAULT_TIMEOUT_S: f64 = 60.0;

/// A coupled case file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoupledCase {
    /// Case name; the default output folder is `results/<name>`.
    pub name: String,
    /// 2 or 3.
    pub dimension: u32,
    /// Simulated end time, s.
    pub end_time: f64,
    /// Interval between particle outputs, s.
    pub output_interval: f64,
    /// Interval between probe samples, s (default `output_interval`).
    pub probe_interval: Option<f64>,
    /// Gravity, m/s^2 (the participants' business; checked for its length here).
    pub gravity: Option<Vec<f64>>,
    /// Interval between checkpoints, s (the coupler turns it into the plan's `checkpoint_every`).
    pub checkpoint_interval: Option<f64>,
    /// The fluid solver's section (opaque).
    #[allow(dead_code)] // opaque: the participants read it
    pub fluid: Option<IgnoredAny>,
    /// The solid solver's section (opaque).
    #[allow(dead_code)] // opaque: the participants read it
    pub solid: Option<IgnoredAny>,
    /// The fake solid participant's section (opaque).
    #[allow(dead_code)] // opaque: the participants read it
    pub fake_solid: Option<IgnoredAny>,
    /// The fake fluid participant's section (opaque).
    #[allow(dead_code)] // opaque: the participants read it
    pub fake_fluid: Option<IgnoredAny>,
    /// How the two are coupled.
    pub coupling: Option<CouplingSection>,
}

/// `[coupling]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSection {
    /// `"serial-explicit"` (default) or `"parallel-explicit"`.
    pub scheme: Option<Scheme>,
    /// The time window, s (default: the fluid's suggested step from its hello).
    pub time_window: Option<f64>,
    /// Solid sub-steps per window (default: ceil(dt_w / the solid's stable step)).
    pub substeps: Option<u32>,
    /// The longest any participant may stay silent, s (default 60).
    pub timeout: Option<f64>,
    /// The fluid participant's program (default: `fluid-solver` next to the coupler, else on PATH).
    pub fluid_executable: Option<String>,
    /// The solid participant's program (default: `solid-solver` next to the coupler, else on PATH).
    pub solid_executable: Option<String>,
    /// Extra arguments appended to the fluid's command line.
    pub fluid_args: Option<Vec<String>>,
    /// Extra arguments appended to the solid's command line.
    pub solid_args: Option<Vec<String>>,
    /// Implicit scheme only (not in this version): an error when present.
    pub max_iterations: Option<IgnoredAny>,
    /// Implicit scheme only (not in this version): an error when present.
    pub convergence: Option<IgnoredAny>,
    /// Implicit scheme only (not in this version): an error when present.
    pub acceleration: Option<IgnoredAny>,
}

/// The checked case with defaults filled in.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// Absolute path of the case file.
    pub path: PathBuf,
    /// Its directory.
    pub dir: PathBuf,
    /// Its text as read.
    pub text: String,
    /// The `--set` overrides (passed on to the participants).
    pub overrides: Vec<String>,
    /// Case name.
    pub name: String,
    /// 2 or 3.
    pub dimension: u32,
    /// End time, s.
    pub end_time: f64,
    /// Output interval, s.
    pub output_interval: f64,
    /// Probe interval, s.
    pub probe_interval: f64,
    /// Gravity as the case gives it (None: the participants' default).
    pub gravity: Option<Vec<f64>>,
    /// Checkpoint interval, s (None: no checkpoints).
    pub checkpoint_interval: Option<f64>,
    /// Scheme.
    pub scheme: Scheme,
    /// Requested window, s.
    pub time_window: Option<f64>,
    /// Requested sub-steps.
    pub substeps: Option<u32>,
    /// Silence limit, s.
    pub timeout: f64,
    /// Fluid program as the case names it.
    pub fluid_executable: Option<String>,
    /// Solid program as the case names it.
    pub solid_executable: Option<String>,
    /// Extra fluid arguments.
    pub fluid_args: Vec<String>,
    /// Extra solid arguments.
    pub solid_args: Vec<String>,
    /// Whether the case has a `[fluid]` and a `[solid]` table (our solvers need theirs).
    pub tables: [bool; 2],
    /// `fluid.dx` and `solid.dx` as the case (with overrides) gives them, for the report (the
    /// participants check them).
    pub spacings: [Option<f64>; 2],
}

/// Whether `a` is a whole multiple (at least 1) of `b`.
pub fn whole_multiple(a: f64, b: f64) -> bool {
    let r = a / b;
    r.is_finite() && r.round() >= 1.0 && (r - r.round()).abs() <= 1e-6 * r.max(1.0)
}

/// Loads and checks the header and `[coupling]`, with every error located.
pub fn load(path: &Path, overrides: &[String]) -> Result<Resolved, CaseError> {
    let loaded = sph_core::case::load::<CoupledCase>(path, overrides)?;
    let mut ck = loaded.checker;
    let c = loaded.case;
    check_header(
        &mut ck,
        &c.name,
        c.dimension,
        c.end_time,
        c.output_interval,
        c.probe_interval,
        c.gravity.as_deref(),
    );
    let probe_interval = c.probe_interval.unwrap_or(c.output_interval);
    if c.output_interval > 0.0
        && probe_interval > 0.0
        && !whole_multiple(c.output_interval, probe_interval)
    {
        ck.error(
            "output_interval",
            format!(
                "must be a whole multiple of probe_interval ({probe_interval} s), got {} s",
                c.output_interval
            ),
        );
    }
    if let Some(ci) = c.checkpoint_interval {
        ck.positive("checkpoint_interval", ci, "s");
    }
    let cp = c.coupling.unwrap_or_default();
    if let Some(w) = cp.time_window {
        ck.positive("coupling.time_window", w, "s");
    }
    if cp.substeps == Some(0) {
        ck.error("coupling.substeps", "must be at least 1");
    }
    let timeout = cp.timeout.unwrap_or(DEFAULT_TIMEOUT_S);
    if cp.timeout.is_some() {
        ck.positive("coupling.timeout", timeout, "s");
    }
    for (key, present) in [
        ("coupling.max_iterations", cp.max_iterations.is_some()),
        ("coupling.convergence", cp.convergence.is_some()),
        ("coupling.acceleration", cp.acceleration.is_some()),
    ] {
        if present {
            ck.error(
                key,
                "only meaningful for an implicit scheme, which this version does not have yet",
            );
        }
    }
    for (key, v) in [
        ("coupling.fluid_executable", &cp.fluid_executable),
        ("coupling.solid_executable", &cp.solid_executable),
    ] {
        if v.as_deref().is_some_and(|s| s.trim().is_empty()) {
            ck.error(key, "must not be empty");
        }
    }
    ck.finish()?;
    let spacings = spacings(&loaded.text, overrides);
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    Ok(Resolved {
        dir: abs
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from(".")),
        path: abs,
        text: loaded.text,
        overrides: overrides.to_vec(),
        name: c.name,
        dimension: c.dimension,
        end_time: c.end_time,
        output_interval: c.output_interval,
        probe_interval,
        gravity: c.gravity,
        checkpoint_interval: c.checkpoint_interval,
        scheme: cp.scheme.unwrap_or(Scheme::SerialExplicit),
        time_window: cp.time_window,
        substeps: cp.substeps,
        timeout,
        fluid_executable: cp.fluid_executable,
        solid_executable: cp.solid_executable,
        fluid_args: cp.fluid_args.unwrap_or_default(),
        solid_args: cp.solid_args.unwrap_or_default(),
        tables: [c.fluid.is_some(), c.solid.is_some()],
        spacings,
    })
}

/// `fluid.dx` and `solid.dx` of the case text with the overrides applied (None where absent or not a
/// number).
fn spacings(text: &str, overrides: &[String]) -> [Option<f64>; 2] {
    use sph_core::case::node::{apply_override, parse_document, Value};
    let Ok(mut root) = parse_document(text) else {
        return [None, None];
    };
    for ov in overrides {
        let _ = apply_override(&mut root, ov);
    }
    ["fluid.dx", "solid.dx"].map(|k| match root.get(k).map(|n| &n.value) {
        Some(Value::Float(v)) => Some(*v),
        Some(Value::Int(v)) => Some(*v as f64),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load_str(text: &str) -> Result<Resolved, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(&p, text).unwrap();
        load(&p, &[]).map_err(|e| e.to_string())
    }

    const HEAD: &str = "name = \"x\"\ndimension = 2\nend_time = 1.0\noutput_interval = 0.1\nprobe_interval = 0.01\n";

    #[test]
    fn opaque_sections_and_defaults() {
        let r = load_str(&format!(
            "{HEAD}[fluid]\ndx = 1\n[[fluid.blocks]]\nmin = [0, 0]\n[solid]\nwhatever = \"y\"\n[coupling]\nscheme = \"parallel-explicit\"\n"
        ))
        .unwrap();
        assert_eq!(r.scheme, Scheme::ParallelExplicit);
        assert_eq!(r.timeout, DEFAULT_TIMEOUT_S);
        assert_eq!(r.probe_interval, 0.01);
    }

    #[test]
    fn errors_are_located_and_all_reported() {
        let e = load_str(
            "name = \"x\"\ndimension = 2\nend_time = 1.0\noutput_interval = 0.1\nprobe_interval = 0.03\nbogus = 1\n[coupling]\ntimeout = 0\nmax_iterations = 5\n",
        )
        .unwrap_err();
        assert!(e.contains("bogus") && e.contains("unknown key"), "{e}");
        assert!(e.contains("whole multiple of probe_interval"), "{e}");
        assert!(e.contains("coupling.timeout"), "{e}");
        assert!(
            e.contains("coupling.max_iterations") && e.contains("implicit"),
            "{e}"
        );
    }

    #[test]
    fn multiples() {
        assert!(whole_multiple(0.01, 0.002));
        assert!(whole_multiple(0.02, 0.0005));
        assert!(!whole_multiple(0.01, 0.003));
        assert!(!whole_multiple(0.001, 0.002));
    }
}
