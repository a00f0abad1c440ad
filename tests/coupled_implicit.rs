//! Implicit coupling end to end with the real solvers, at the coarse CI resolution (1.25 mm): the
//! rubber gate with a window of four fluid steps against the explicit run, and a gate ten times
//! lighter, where the added mass dominates, with serial-explicit and serial-implicit (IQN-ILS).

use std::path::Path;
use std::process::Command;

use spillway_tests::{
    binary, case, probe_column, read_probes, read_summary, reference_column, rms_against,
};

/// The coarse resolution of CI (as `coupled_gate.rs`).
const COARSE: [&str; 4] = ["--set", "fluid.dx=0.00125", "--set", "solid.dx=0.00125"];

/// Runs the rubber gate with `extra` into `out`; asserts it completed; returns the summary.
fn gate(out: &Path, extra: &[&str]) -> serde_json::Value {
    let o = Command::new(binary("coupler"))
        .arg("run")
        .arg(case("rubber_gate_2d.toml"))
        .arg("--out")
        .arg(out)
        .args(COARSE)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "coupler failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let s = read_summary(out);
    assert_eq!(s["status"], "completed", "{s}");
    s
}

/// The gate tip's horizontal displacement at the last probe row, m.
fn last_tip_dx(out: &Path) -> f64 {
    let (header, rows) = read_probes(out);
    let c = header.iter().position(|h| h == "gate_tip_dx").unwrap();
    rows.last().unwrap()[c]
}

/// Every window of an implicit run converged: the summary's count of windows is the plan's and none
/// was accepted at `max_iterations`.
fn converged_everywhere(s: &serde_json::Value) {
    let it = &s["iterations"];
    assert_eq!(it["windows"], s["windows"], "{it}");
    assert_eq!(it["unconverged_windows"], 0, "{it}");
    assert!(
        it["max"].as_u64().unwrap() < it["max_iterations"].as_u64().unwrap(),
        "{it}"
    );
}

/// Source: Antoci, Gallati & Sibilla 2007 (the experiment's gate-tip displacement, cases/reference/),
/// and the explicit run. Up to 0.044 s (past the experiment's sample at 0.0436 s), serial-implicit with
/// a window of four fluid steps (6.25e-5 s) converges in every window and its RMS error against the
/// experiment stays within 1% of the serial-explicit run's at the fluid's own step (1.5625e-5 s): the
/// converged iterations recover what the explicit scheme needs four times as many windows for (the
/// explicit scheme at the long window is the iteration 0 of each window, which the implicit one
/// corrects). Both RMS errors are taken here from the runs' probes at the experiment's points up to
/// 0.044 s (two), the simulation interpolated linearly.
#[test]
fn implicit_gate_at_four_fluid_steps_per_window_matches_explicit() {
    // The explicit run is the coarse gate of `coupled_gate.rs` (to 0.2 s, shared), read to 0.044 s.
    let ex_out = crate::coupled_gate::coarse_explicit_gate();
    let ex = read_summary(&ex_out);
    let dt = ex["time_window"].as_f64().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let im_out = dir.path().join("implicit");
    let window = format!("coupling.time_window={:e}", 4.0 * dt);
    let im = gate(
        &im_out,
        &[
            "--end-time",
            "0.044",
            "--set",
            "coupling.scheme=\"serial-implicit\"",
            "--set",
            &window,
        ],
    );
    assert!(
        (im["time_window"].as_f64().unwrap() - 4.0 * dt).abs() < 1e-12,
        "{}",
        im["time_window"]
    );
    converged_everywhere(&im);
    let (te, ve) = reference_column("antoci2007_gate_experiment_dx.csv", "dx");
    let rms_to = |out: &Path| {
        let (header, rows) = read_probes(&out.join("solid"));
        let (t, v) = (
            probe_column(&header, &rows, "t"),
            probe_column(&header, &rows, "gate_tip_dx"),
        );
        rms_against(&te, &ve, &t, &v, 0.0, 0.044)
    };
    let (e, i) = (rms_to(&ex_out), rms_to(&im_out));
    let it = &im["iterations"];
    eprintln!(
        "gate to 0.044 s: explicit (dt_w {dt:e} s) RMS dx {e:.4e} m; serial-implicit (dt_w {:e} s) RMS dx {i:.4e} m, iterations/window mean {} max {}",
        4.0 * dt,
        it["mean"],
        it["max"]
    );
    assert!(i <= 1.01 * e, "implicit RMS {i} m, explicit {e} m");
}

/// A gate ten times lighter (solid.density = 110 kg/m^3), where the water's added mass is some 45
/// times the gate's own, at the fluid's own step, to 2 ms:
///
/// * serial-implicit with IQN-ILS converges in every window, and the answer does not depend on the
///   tolerance (convergence 1e-3 and 1e-4 agree to 5%): the coupling is converged;
/// * the lighter gate moves at least as far as the experiment's gate (1100 kg/m^3, serial-explicit,
///   stable there) under the same load: Newton's second law with less inertia;
/// * serial-explicit degrades: its tip is more than ten times the converged implicit answer.
#[test]
fn light_gate_explicit_degrades_implicit_stays_stable() {
    let dir = tempfile::tempdir().unwrap();
    let light = ["--set", "solid.density=110", "--end-time", "0.002"];
    let implicit = ["--set", "coupling.scheme=\"serial-implicit\""];
    let heavy_out = dir.path().join("heavy");
    gate(&heavy_out, &["--end-time", "0.002"]);
    let ex_out = dir.path().join("explicit");
    gate(&ex_out, &light);
    let im_out = dir.path().join("implicit");
    let im = gate(&im_out, &[&light[..], &implicit[..]].concat());
    converged_everywhere(&im);
    let tight_out = dir.path().join("implicit-tight");
    let tight = gate(
        &tight_out,
        &[
            &light[..],
            &implicit[..],
            &["--set", "coupling.convergence=1e-4"],
        ]
        .concat(),
    );
    converged_everywhere(&tight);
    let (heavy, ex, im_dx, tight_dx) = (
        last_tip_dx(&heavy_out),
        last_tip_dx(&ex_out),
        last_tip_dx(&im_out),
        last_tip_dx(&tight_out),
    );
    eprintln!(
        "gate tip dx at 2 ms: 1100 kg/m^3 explicit {heavy:.4e} m; 110 kg/m^3: explicit {ex:.4e} m, implicit {im_dx:.4e} m (iterations mean {} max {}), implicit at 1e-4 {tight_dx:.4e} m (mean {} max {})",
        im["iterations"]["mean"],
        im["iterations"]["max"],
        tight["iterations"]["mean"],
        tight["iterations"]["max"]
    );
    assert!(
        (im_dx - tight_dx).abs() <= 0.05 * tight_dx.abs(),
        "implicit at 1e-3: {im_dx} m, at 1e-4: {tight_dx} m"
    );
    assert!(tight_dx >= heavy, "light {tight_dx} m, heavy {heavy} m");
    assert!(
        ex.abs() > 10.0 * tight_dx.abs(),
        "explicit {ex} m, converged implicit {tight_dx} m"
    );
}

/// The light gate (110 kg/m^3) with the finite-element solid in the SPH solid's place: serial-explicit
/// degrades with it too (the instability is the coupling's, not the SPH solid's: more than ten times
/// the converged answer, or diverging outright: since the gate's clamp edge is a mesh line, 1 mm
/// shorter and stiffer than the nearest-node clamp it had, the growth reaches the implicit solid's
/// Newton limit within 2 ms), and serial-implicit with IQN-ILS converges in every window to within 5% of
/// the SPH solid's converged answer (source: the other solver; at 2 ms the tip's motion is set by the
/// water's added mass, and the two solids' bending stiffness, which differs by tens of percent at this
/// resolution, has not yet had a say).
#[test]
fn light_gate_with_the_fem_solid_implicit_matches_the_sph_solid() {
    let dir = tempfile::tempdir().unwrap();
    let fem = binary("fem-solid");
    let fem = ["--solid-exe", fem.to_str().unwrap()];
    let light = ["--set", "solid.density=110", "--end-time", "0.002"];
    let implicit = ["--set", "coupling.scheme=\"serial-implicit\""];
    let sph_out = dir.path().join("sph-implicit");
    gate(&sph_out, &[&light[..], &implicit[..]].concat());
    let fem_im_out = dir.path().join("fem-implicit");
    let im = gate(&fem_im_out, &[&light[..], &implicit[..], &fem[..]].concat());
    converged_everywhere(&im);
    let (sph, fem_im) = (last_tip_dx(&sph_out), last_tip_dx(&fem_im_out));
    eprintln!(
        "light gate tip dx at 2 ms: SPH solid implicit {sph:.4e} m; FE solid implicit {fem_im:.4e} m (iterations mean {} max {})",
        im["iterations"]["mean"], im["iterations"]["max"]
    );
    assert!(
        (fem_im - sph).abs() <= 0.05 * sph.abs(),
        "FE {fem_im} m, SPH {sph} m"
    );
    // serial-explicit: completes far off the converged answer, or the solid diverges
    let fem_ex_out = dir.path().join("fem-explicit");
    let o = Command::new(binary("coupler"))
        .arg("run")
        .arg(case("rubber_gate_2d.toml"))
        .arg("--out")
        .arg(&fem_ex_out)
        .args(COARSE)
        .args([&light[..], &fem[..]].concat())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    if o.status.success() {
        let fem_ex = last_tip_dx(&fem_ex_out);
        eprintln!("FE solid explicit {fem_ex:.4e} m");
        assert!(
            fem_ex.abs() > 10.0 * fem_im.abs(),
            "FE explicit {fem_ex} m, implicit {fem_im} m"
        );
    } else {
        eprintln!(
            "FE solid explicit diverged: {}",
            err.lines().last().unwrap_or("")
        );
        assert!(
            err.contains("the solid failed") && err.contains("Newton did not converge"),
            "{err}"
        );
    }
}
