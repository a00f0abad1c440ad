//! The coupled rubber gate in 3D (`cases/rubber_gate_3d.toml`: Antoci et al. 2007 extruded to the
//! SOPHIA-FSI paper's 0.05 m wide tank) with the real solvers as separate processes, at a coarse
//! resolution, against the experiment and against the 2D case at the same spacings.

use std::path::Path;
use std::process::Command;

use spillway_tests::{binary, case, experiment_comparison, read_probes, read_summary};

/// The coarse resolution of this test: the fluid at 5 mm (the tank's water 20 x 10 x 28 particles),
/// the solid at half of it, 2.5 mm (2 particles through the 5 mm gate; the ratio fluid/solid 2 is the
/// largest at which the solid's exchanged band covers the fluid's kernel support, cases/README.md).
const DX_F: f64 = 0.005;
const DX_S: f64 = 0.0025;
/// Simulated time, s: past the experiment's samples at 0.044, 0.084 and 0.121 s (the opening phase;
/// the peak, 46 mm at 0.16 s, lies beyond it).
const END: &str = "0.125";

/// Runs `case_file` at the coarse spacings to `END` into `out`; asserts it completed and left no
/// shared-memory service behind; returns the coupler's summary.
fn run(case_file: &str, out: &Path) -> serde_json::Value {
    let o = Command::new(binary("coupler"))
        .arg("run")
        .arg(case(case_file))
        .arg("--out")
        .arg(out)
        .args(["--set", &format!("fluid.dx={DX_F}")])
        .args(["--set", &format!("solid.dx={DX_S}")])
        .args(["--set", "output_interval=0.02"])
        .args(["--end-time", END])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "coupler failed on {case_file} ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let s = read_summary(out);
    assert_eq!(s["status"], "completed", "{s}");
    let left = coupler::leftover_services(s["run_id"].as_str().unwrap());
    assert!(left.is_empty(), "services left behind: {left:?}");
    assert_eq!(s["probe_rows_one_sided"]["fluid_only"], 0, "{s}");
    assert_eq!(s["probe_rows_one_sided"]["solid_only"], 0, "{s}");
    s
}

/// The RMS error of `probe` against the experiment, m, and the number of the experiment's points it
/// covers.
fn rms_vs_experiment(solid_summary: &serde_json::Value, probe: &str) -> (f64, u64) {
    let exp = experiment_comparison(solid_summary, probe);
    (
        exp["rms_abs_error"].as_f64().unwrap(),
        exp["points"].as_u64().unwrap(),
    )
}

/// The columns `names` of a run's merged `probes.csv`, with `t` first.
fn columns(out: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    let (header, rows) = read_probes(out);
    std::iter::once("t")
        .chain(names.iter().copied())
        .map(|n| {
            let c = header
                .iter()
                .position(|h| h == n)
                .unwrap_or_else(|| panic!("no column {n} in {header:?}"));
            rows.iter().map(|r| r[c]).collect()
        })
        .collect()
}

/// Source: the lattice of `cases/rubber_gate_3d.toml` at these spacings (particles at
/// `min + (i + 1/2) dx`); Antoci, Gallati & Sibilla 2007, the experiment's gate-tip displacement
/// (digitised, in `cases/reference/`); and the 2D case at the same spacings.
///
/// - Counts: 20 x 10 x 28 = 5,600 fluid particles (0.1 x 0.05 x 0.14 m at 5 mm); the gate 2 x 20 x 34
///   = 1,360 solid particles (0.005 x 0.05 x 0.085 m at 2.5 mm), the 6 mm clamp's 2 rows of them,
///   2 x 20 x 2 = 80, clamped; every solid particle on the interface (the gate is thinner than twice
///   the solid's exchange depth); the fluid's walls, 39,206 particles (tank, side walls and the rigid
///   wall at 5 mm, as `fluid-solver check` counts them), plus the 1,360 structure particles.
/// - Against the experiment: issue 4's bound for the 2D CI run, RMS of dx below 8 mm, over the
///   experiment's points the run reaches (4 to 0.125 s: the opening phase).
/// - Against 2D: with no side gaps, free-slip side walls and a gate clamped across the whole width,
///   the flow is the 2D one extruded. What differs: the gate's bending stiffness, plane strain in 2D
///   (`E / (1 - nu^2)`) and, with free side edges, between that and `E` in 3D (a plate 10 times as
///   wide as thick), i.e. up to `1 / (1 - nu^2) - 1` = 19% more deflection at nu = 0.4 for the same
///   load; and the fluid's kernel, `h = 1.2 dx` in 3D against 1.3 dx in 2D (the defaults). Bound: the
///   3D tip's dx within 25% of the 2D's peak dx of every probe time (the 19% and a margin for the
///   kernel). Measured when this test was written: 15% (5.6 mm at 0.018 s, the 3D gate opening
///   sooner), the 3D gate 12-14% further open from 0.08 s on.
#[test]
fn coarse_3d_gate_follows_the_experiment_and_the_2d_gate() {
    let dir = tempfile::tempdir().unwrap();
    let out3 = dir.path().join("gate3d");
    let out2 = dir.path().join("gate2d");
    let t0 = std::time::Instant::now();
    let s3 = run("rubber_gate_3d.toml", &out3);
    let wall3 = t0.elapsed().as_secs_f64();
    run("rubber_gate_2d.toml", &out2);
    let fluid = read_summary(&out3.join("fluid"));
    let solid = read_summary(&out3.join("solid"));
    assert_eq!(fluid["dimension"], 3, "{fluid}");
    assert_eq!(fluid["fluid_particles"], 5600, "{fluid}");
    assert_eq!(solid["particles"], 1360, "{solid}");
    assert_eq!(solid["clamped_particles"], 80, "{solid}");
    assert_eq!(s3["interface_count"], 1360, "{s3}");
    assert_eq!(fluid["wall_particles"], 39206 + 1360, "{fluid}");
    // every fluid particle is still in the tank
    assert_eq!(fluid["particles_outside_domain"], 0, "{fluid}");

    let (rms_dx, n_dx) = rms_vs_experiment(&solid, "gate_tip_dx");
    let (rms_dz, n_dz) = rms_vs_experiment(&solid, "gate_tip_dz");
    let (rms_dx2, _) = rms_vs_experiment(&read_summary(&out2.join("solid")), "gate_tip_dx");
    eprintln!(
        "coarse 3D gate to {END} s ({wall3:.1} s wall): RMS against the experiment dx {rms_dx:.4e} m \
         ({n_dx} points), dz {rms_dz:.4e} m ({n_dz} points); the 2D gate at the same spacings: dx \
         {rms_dx2:.4e} m"
    );
    assert!(n_dx >= 4, "{n_dx} experiment points reached");
    assert!(rms_dx < 8e-3, "RMS error of dx {rms_dx} m (bound 8 mm)");

    let c3 = columns(&out3, &["gate_tip_dx"]);
    let c2 = columns(&out2, &["gate_tip_dx"]);
    assert_eq!(c3[0], c2[0], "the same probe times");
    let peak2 = c2[1].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut worst = (0.0f64, 0.0f64);
    for ((t, a), b) in c3[0].iter().zip(&c3[1]).zip(&c2[1]) {
        let d = (a - b).abs();
        if d > worst.0 {
            worst = (d, *t);
        }
    }
    eprintln!(
        "3D against 2D: tip dx differs by at most {:.4e} m (at {:.3} s), {:.1}% of the 2D's peak \
         {peak2:.4e} m",
        worst.0,
        worst.1,
        100.0 * worst.0 / peak2
    );
    assert!(
        worst.0 < 0.25 * peak2,
        "3D tip dx {:.4e} m from the 2D's at {:.3} s (bound 25% of {peak2:.4e} m)",
        worst.0,
        worst.1
    );
}
