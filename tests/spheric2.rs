//! SPHERIC Test 2 (`cases/spheric2_3d.toml`, Kleefsman et al. 2005), 3D, coarse: the dam break onto a
//! box against the experiment's records over its first second (the reservoir draining, the surge
//! reaching the box and the first impact on its front face). The committed runs
//! (docs/validation/spheric2_3d.md) go to 6 s at dx = 50 and 25 mm; this is the 50 mm run's first
//! second, the same steps.

use std::path::Path;

use spillway_tests::*;

const EXPERIMENT: &str = "spheric2_kleefsman2005_exp.csv";

/// The trapezoidal integral of `(t, v)` over `[lo, hi]`.
fn impulse(t: &[f64], v: &[f64], lo: f64, hi: f64) -> f64 {
    (1..t.len())
        .filter(|&k| t[k - 1] >= lo && t[k] <= hi)
        .map(|k| 0.5 * (v[k] + v[k - 1]) * (t[k] - t[k - 1]))
        .sum()
}

fn run(out: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    run_ok(
        "fluid-solver",
        &[
            "run",
            case("spheric2_3d.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--end-time",
            "1.0",
            "--set",
            "output_interval=0.5",
        ],
    );
    let s = read_summary(out);
    assert_eq!(s["status"], "completed", "{s}");
    read_probes(out)
}

/// Bounds from the committed 50 mm run (docs/validation/spheric2_3d.md, first second): the water
/// heights' RMS against the experiment at its 1 kHz samples, measured 7.9 mm (H4, in the reservoir) and
/// 15.2 mm (H2, halfway to the box) plus 4 mm (the records' own noise: 2-3 mm between neighbouring
/// samples); the pressure impulse of the first impact on the box's front face (P1-P4 summed over
/// t = 0.3-0.8 s) within 10% of the experiment's (measured -0.7%: the single sensors at this resolution
/// differ by up to 32% each and cancel, the kernel support, 0.12 m, spanning all four, 0.04 m apart; a
/// regression bound on this resolution's value, not a converged one: 25 mm reads -32%).
#[test]
fn spheric2_heights_and_first_impact_against_the_experiment() {
    let tmp = tempfile::tempdir().unwrap();
    let (header, rows) = run(&tmp.path().join("s2"));
    let col = |name: &str| probe_column(&header, &rows, name);
    let ts = col("t");
    for (gauge, bound) in [("H4", 11.9e-3), ("H2", 19.2e-3)] {
        let (te, ve) = reference_column(EXPERIMENT, gauge);
        // A dry gauge (NaN) reads the floor, 0 m.
        let sim: Vec<f64> = col(&gauge.to_lowercase())
            .into_iter()
            .map(|h| if h.is_nan() { 0.0 } else { h })
            .collect();
        let rms = rms_against(&te, &ve, &ts, &sim, 0.0, 1.0);
        eprintln!(
            "SPHERIC 2 (50 mm), {gauge}: RMS {:.1} mm over 0-1 s",
            rms * 1e3
        );
        assert!(rms < bound, "{gauge}: RMS {rms} m");
    }
    let (mut sim, mut exp) = (0.0, 0.0);
    for k in 1..=4 {
        let (te, ve) = reference_column(EXPERIMENT, &format!("P{k}"));
        exp += impulse(&te, &ve, 0.3, 0.8);
        sim += impulse(&ts, &col(&format!("p{k}")), 0.3, 0.8);
    }
    eprintln!(
        "SPHERIC 2 (50 mm), front-face impulse 0.3-0.8 s: {sim:.0} Pa s against {exp:.0} Pa s"
    );
    assert!(
        (sim / exp - 1.0).abs() < 0.10,
        "impulse {sim} against {exp}"
    );
}
