//! Buchner 2002's dam break onto a wall (`cases/dam_break_buchner_2d.toml`), 2D, at the committed
//! baseline's dx = 10 mm (H/60) with today's defaults: the wall pressures P1 and P2 against the
//! experiment after the impact (the quasi-static phase, t sqrt(g/H) in [4, 6]), and the time of P1's
//! first rise against the experiment's. The impact's peak itself is left out: at this resolution it
//! is a spike whose value changes with round-off (docs/validation/dam_break_buchner_2d.md). A second
//! test runs the impact coarse with shifting and the Riemann solver (docs/validation/riemann.md).

use spillway_tests::*;

const H: f64 = 0.6;
const G: f64 = 9.81;

/// Runs the case into `out` to t* = 6.05 with the `--set` values `sets`: the probe times in t*
/// (`t sqrt(g/H)`) and a sensor's pressure (`"P1"`, `"P2"`) in `rho g H` at them.
fn run_to_6(out: &std::path::Path, sets: &[&str]) -> (Vec<f64>, impl Fn(&str) -> Vec<f64>) {
    let t_scale = (H / G).sqrt();
    let end = format!("{}", 6.05 * t_scale);
    let case = case("dam_break_buchner_2d.toml");
    let mut args = vec![
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--end-time",
        &end,
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    run_ok("fluid-solver", &args);
    let (header, rows) = read_probes(out);
    let ts = probe_column(&header, &rows, "t")
        .iter()
        .map(|t| t / t_scale)
        .collect();
    let p_scale = 1000.0 * G * H;
    let pressure = move |sensor: &str| {
        probe_column(&header, &rows, &sensor.to_lowercase())
            .iter()
            .map(|p| p / p_scale)
            .collect()
    };
    (ts, pressure)
}

/// Bounds from the committed H/60 run (docs/validation/dam_break_buchner_2d.md): the quasi-static RMS
/// against the experiment, measured 0.341 (P1) and 0.220 (P2) rho g H, plus 0.05 rho g H (the
/// experiment's own point-to-point scatter there, up to 0.1); P1's first rise above 0.1 rho g H at
/// most 0.6 t* after the experiment's 2.49 and 0.2 before it (measured 2.94: 0.45 late, the
/// baseline's known delay, a thin jet at zero pressure reaching the sensor first).
#[test]
fn buchner_wall_pressures_after_the_impact() {
    let tmp = tempfile::tempdir().unwrap();
    let (ts, pressure) = run_to_6(&tmp.path().join("bu"), &["output_interval=0.5"]);
    for (sensor, bound) in [("P1", 0.391), ("P2", 0.270)] {
        let (te, ve) = reference_column(&format!("buchner2002_exp_pressure_{sensor}.csv"), sensor);
        let vs = pressure(sensor);
        let rms = rms_against(&te, &ve, &ts, &vs, 4.0, 6.0);
        eprintln!("Buchner H/60, {sensor}: quasi-static RMS {rms:.3} rho g H");
        assert!(rms < bound, "{sensor}: quasi-static RMS {rms}");
        if sensor == "P1" {
            let rise =
                |t: &[f64], v: &[f64]| t.iter().zip(v).find(|(_, p)| **p > 0.1).map(|(t, _)| *t);
            let (re, rs) = (rise(&te, &ve).unwrap(), rise(&ts, &vs).unwrap());
            eprintln!(
                "Buchner H/60, P1 first above 0.1 rho g H at t* {rs:.3} (experiment {re:.3})"
            );
            assert!(
                rs > re - 0.2 && rs < re + 0.6,
                "P1 rises at t* {rs}, the experiment at {re}"
            );
        }
    }
}

/// The impact with delta-plus shifting and the low-dissipation Riemann solver over the continuity
/// density (docs/validation/riemann.md), coarse: H/30 (dx = 20 mm) to t* = 6.05, about 10 s. Bounds
/// from the committed H/30 run: P1's largest value over the first contact (t* in [2.4, 3.0]) within
/// 0.3 rho g H of the experiment's peak 0.687 (measured 0.649; the continuity density alone reads a
/// spike of 1.565 there), P1's first rise above 0.1 rho g H within 0.3 t* of the experiment's 2.49
/// (measured 2.63), and P1's quasi-static RMS below 0.241 rho g H (measured 0.191 plus the 0.05 of the
/// test above; the continuity density alone: 0.251).
#[test]
fn buchner_impact_with_shifting_and_riemann_solver() {
    let tmp = tempfile::tempdir().unwrap();
    let (ts, pressure) = run_to_6(
        &tmp.path().join("bu30"),
        &[
            "output_interval=1.0",
            "fluid.dx=0.02",
            "fluid.numerics.density=\"continuity\"",
            "fluid.numerics.shifting=\"delta-plus\"",
            "fluid.numerics.riemann=\"low-dissipation\"",
        ],
    );
    let vs = pressure("P1");
    let (te, ve) = reference_column("buchner2002_exp_pressure_P1.csv", "P1");
    let first_contact = ts
        .iter()
        .zip(&vs)
        .filter(|(t, _)| (2.4..=3.0).contains(*t))
        .map(|(_, p)| *p)
        .fold(f64::NEG_INFINITY, f64::max);
    let rise = |t: &[f64], v: &[f64]| t.iter().zip(v).find(|(_, p)| **p > 0.1).map(|(t, _)| *t);
    let (re, rs) = (rise(&te, &ve).unwrap(), rise(&ts, &vs).unwrap());
    let rms = rms_against(&te, &ve, &ts, &vs, 4.0, 6.0);
    eprintln!(
        "Buchner H/30, continuity + shifting + Riemann: P1 over the first contact {first_contact:.3}, \
         first above 0.1 at t* {rs:.3} (experiment {re:.3}), quasi-static RMS {rms:.3} rho g H"
    );
    assert!(
        (first_contact - 0.687).abs() < 0.3,
        "P1 over the first contact: {first_contact} rho g H"
    );
    assert!(
        (rs - re).abs() < 0.3,
        "P1 rises at t* {rs}, the experiment at {re}"
    );
    assert!(rms < 0.241, "P1 quasi-static RMS {rms}");
}
