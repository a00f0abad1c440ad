//! The coupled case as the coupler sees it: the shared header and `[coupling]`; the participants'
//! sections (`[fluid]`, `[solid]`, and the fakes' `[fake_solid]`, `[fake_fluid]`) are opaque here and
//! checked by the participants themselves (`<exe> check CASE --participant`).

use std::path::{Path, PathBuf};

use coupler::Scheme;
use serde::de::IgnoredAny;
use serde::Deserialize;
use spillway_infra::case::{check_header, CaseError};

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
    /// A launcher that starts the fluid participant (its program and arguments, which the
    /// participant's command line follows): `["mpirun", "-np", "4"]` runs the fluid as an MPI job.
    pub fluid_launcher: Option<Vec<String>>,
    /// As `fluid_launcher`, for the solid participant.
    pub solid_launcher: Option<Vec<String>>,
    /// Implicit schemes: iterations per window at most (default 20).
    pub max_iterations: Option<u64>,
    /// Implicit schemes: the relative residual a window must reach (default 1e-3).
    pub convergence: Option<f64>,
    /// Implicit schemes: `"iqn-ils"` (default), `"aitken"` or `"constant"`.
    pub acceleration: Option<AccelerationKind>,
    /// Implicit schemes: the constant relaxation factor, or the first one of Aitken and IQN-ILS
    /// (default 0.5).
    pub relaxation: Option<f64>,
    /// IQN-ILS: past windows whose columns are reused (default 0).
    pub reuse_windows: Option<u32>,
    /// IQN-ILS: the QR filter's threshold (default 1e-3).
    pub filter: Option<f64>,
    /// Implicit schemes: end the run when a window reaches `max_iterations` unconverged (default
    /// false: a warning).
    pub require_convergence: Option<bool>,
}

/// `coupling.acceleration`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AccelerationKind {
    /// Constant under-relaxation.
    Constant,
    /// Aitken dynamic relaxation.
    Aitken,
    /// IQN-ILS.
    IqnIls,
}

/// Default `coupling.convergence`.
pub const DEFAULT_CONVERGENCE: f64 = 1e-3;
/// Default `coupling.max_iterations`.
pub const DEFAULT_MAX_ITERATIONS: u64 = 20;
/// Default `coupling.relaxation`.
pub const DEFAULT_RELAXATION: f64 = 0.5;
/// Default `coupling.reuse_windows`.
pub const DEFAULT_REUSE_WINDOWS: u32 = 0;
/// Default `coupling.filter`.
pub const DEFAULT_FILTER: f64 = 1e-3;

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
    /// The implicit schemes' settings (None for an explicit scheme).
    pub implicit: Option<super::implicit::Settings>,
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
    /// The fluid's launcher and its arguments (empty: none).
    pub fluid_launcher: Vec<String>,
    /// The solid's launcher and its arguments (empty: none).
    pub solid_launcher: Vec<String>,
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
    let loaded = spillway_infra::case::load::<CoupledCase>(path, overrides)?;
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
    let scheme = cp.scheme.unwrap_or(Scheme::SerialExplicit);
    let implicit = implicit_settings(&mut ck, &cp, scheme);
    for (key, v) in [
        ("coupling.fluid_executable", &cp.fluid_executable),
        ("coupling.solid_executable", &cp.solid_executable),
    ] {
        if v.as_deref().is_some_and(|s| s.trim().is_empty()) {
            ck.error(key, "must not be empty");
        }
    }
    for (key, v) in [
        ("coupling.fluid_launcher", &cp.fluid_launcher),
        ("coupling.solid_launcher", &cp.solid_launcher),
    ] {
        match v.as_deref() {
            Some([]) => ck.error(
                key,
                "must name the launcher's program first, e.g. [\"mpirun\", \"-np\", \"4\"] (leave \
                 the key out to start the participant itself)",
            ),
            Some([program, ..]) if program.trim().is_empty() => ck.error(
                key,
                "its first element (the launcher's program) must not be empty",
            ),
            _ => {}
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
        scheme,
        implicit,
        time_window: cp.time_window,
        substeps: cp.substeps,
        timeout,
        fluid_executable: cp.fluid_executable,
        solid_executable: cp.solid_executable,
        fluid_args: cp.fluid_args.unwrap_or_default(),
        solid_args: cp.solid_args.unwrap_or_default(),
        fluid_launcher: cp.fluid_launcher.unwrap_or_default(),
        solid_launcher: cp.solid_launcher.unwrap_or_default(),
        tables: [c.fluid.is_some(), c.solid.is_some()],
        spacings,
    })
}

/// Checks `[coupling]`'s implicit keys: with an explicit scheme each is an error; otherwise the
/// ranges, and the IQN-ILS keys only with `acceleration = "iqn-ils"`.
fn implicit_settings(
    ck: &mut spillway_infra::case::Checker,
    cp: &CouplingSection,
    scheme: Scheme,
) -> Option<super::implicit::Settings> {
    use coupler::acceleration::Method;
    let given = [
        ("coupling.max_iterations", cp.max_iterations.is_some()),
        ("coupling.convergence", cp.convergence.is_some()),
        ("coupling.acceleration", cp.acceleration.is_some()),
        ("coupling.relaxation", cp.relaxation.is_some()),
        ("coupling.reuse_windows", cp.reuse_windows.is_some()),
        ("coupling.filter", cp.filter.is_some()),
        (
            "coupling.require_convergence",
            cp.require_convergence.is_some(),
        ),
    ];
    if !scheme.is_implicit() {
        for (key, present) in given {
            if present {
                ck.error(
                    key,
                    format!(
                        "only meaningful with an implicit scheme (coupling.scheme = \"serial-implicit\" or \"parallel-implicit\"); this case's scheme is {}",
                        scheme.as_str()
                    ),
                );
            }
        }
        return None;
    }
    let convergence = cp.convergence.unwrap_or(DEFAULT_CONVERGENCE);
    if !(convergence.is_finite() && convergence > 0.0 && convergence < 1.0) {
        ck.error(
            "coupling.convergence",
            format!("must be a relative residual between 0 and 1 (exclusive), got {convergence}"),
        );
    }
    let max_iterations = cp.max_iterations.unwrap_or(DEFAULT_MAX_ITERATIONS);
    if max_iterations == 0 {
        ck.error("coupling.max_iterations", "must be at least 1");
    }
    let kind = cp.acceleration.unwrap_or(AccelerationKind::IqnIls);
    let omega = cp.relaxation.unwrap_or(DEFAULT_RELAXATION);
    if !(omega.is_finite() && omega > 0.0 && omega <= 1.0) {
        ck.error(
            "coupling.relaxation",
            format!("must be in (0, 1], got {omega}"),
        );
    }
    if kind != AccelerationKind::IqnIls {
        for (key, present) in [
            ("coupling.reuse_windows", cp.reuse_windows.is_some()),
            ("coupling.filter", cp.filter.is_some()),
        ] {
            if present {
                ck.error(
                    key,
                    "only meaningful with coupling.acceleration = \"iqn-ils\"",
                );
            }
        }
    }
    let filter = cp.filter.unwrap_or(DEFAULT_FILTER);
    if !(filter.is_finite() && filter > 0.0 && filter < 1.0) {
        ck.error(
            "coupling.filter",
            format!("must be between 0 and 1 (exclusive), got {filter}"),
        );
    }
    let method = match kind {
        AccelerationKind::Constant => Method::Constant { omega },
        AccelerationKind::Aitken => Method::Aitken { omega0: omega },
        AccelerationKind::IqnIls => Method::IqnIls {
            omega0: omega,
            reuse: cp.reuse_windows.unwrap_or(DEFAULT_REUSE_WINDOWS) as usize,
            filter,
        },
    };
    Some(super::implicit::Settings {
        convergence,
        max_iterations,
        method,
        require_convergence: cp.require_convergence.unwrap_or(false),
    })
}

/// `fluid.dx` and `solid.dx` of the case text with the overrides applied (None where absent or not a
/// number).
fn spacings(text: &str, overrides: &[String]) -> [Option<f64>; 2] {
    use spillway_infra::case::node::{apply_override, parse_document, Value};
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
    fn implicit_keys_are_checked_and_located() {
        let r = load_str(&format!("{HEAD}[coupling]\nscheme = \"serial-implicit\"\n")).unwrap();
        let s = r.implicit.unwrap();
        assert_eq!(s.convergence, DEFAULT_CONVERGENCE);
        assert_eq!(s.max_iterations, DEFAULT_MAX_ITERATIONS);
        assert!(matches!(
            s.method,
            coupler::acceleration::Method::IqnIls { reuse: 0, .. }
        ));
        let e = load_str(&format!(
            "{HEAD}[coupling]\nscheme = \"serial-implicit\"\nconvergence = 0\nmax_iterations = 0\nacceleration = \"aitken\"\nreuse_windows = 3\nrelaxation = 1.5\n"
        ))
        .unwrap_err();
        for key in [
            "coupling.convergence",
            "coupling.max_iterations",
            "coupling.reuse_windows",
            "coupling.relaxation",
        ] {
            assert!(e.contains(key), "{key} not named in:\n{e}");
        }
        assert!(e.contains("c.toml"), "the file is named:\n{e}");
        let e = load_str(&format!(
            "{HEAD}[coupling]\nscheme = \"serial-implicit\"\nacceleration = \"broyden\"\n"
        ))
        .unwrap_err();
        assert!(
            e.contains("coupling.acceleration") && e.contains("iqn-ils"),
            "{e}"
        );
        let e = load_str(&format!("{HEAD}[coupling]\nconvergence = 1e-4\n")).unwrap_err();
        assert!(
            e.contains("coupling.convergence") && e.contains("serial-explicit"),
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
