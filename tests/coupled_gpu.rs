//! The GPU fluid in coupled runs (issue 13), against the CPU fluid, its oracle: the same coupled
//! cases with `fluid.backend = "gpu"` (lavapipe in CI) and `"cpu"`, over at least 200 windows.
//!
//! Tolerances: the backends run the same arithmetic in the same order (the stage twins in
//! `fluid-solver/src/gpu/tests.rs` agree to 4e-7 over 40 windows), but a GPU may round a division
//! or fuse a multiply-add differently, and SPH's particle disorder amplifies a rounding difference
//! once it moves a particle across a neighbour's support or a cell edge: the wall pressure's acoustic
//! noise then decorrelates slowly (measured: the gate's load agrees to 5e-8 for 128 windows, to 4e-3
//! of its peak after 640). The solid integrates the load, so its motion agrees far more closely (tip
//! 1e-5 of its peak). The bounds below are those measured figures with a margin of 10 or more,
//! printed by each test.
//!
//! Without a GPU adapter the tests print `SKIPPED` (a failure with `SPILLWAY_REQUIRE_GPU=1`, as CI
//! sets).

use std::path::Path;
use std::process::Command;

use spillway_tests::{binary, case, gpu_ready, read_probes, read_summary};

/// `coupler run CASE --out OUT` with `fluid.backend = backend` and `extra`, asserting success.
fn coupled(case: &Path, out: &Path, backend: &str, extra: &[&str]) -> serde_json::Value {
    let o = Command::new(binary("coupler"))
        .arg("run")
        .arg(case)
        .arg("--out")
        .arg(out)
        .arg("--set")
        .arg(format!("fluid.backend=\"{backend}\""))
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "coupler ({backend}) failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let s = read_summary(out);
    assert_eq!(s["status"], "completed", "{s}");
    s
}

/// Column `name` of a probes.csv.
fn column(dir: &Path, name: &str) -> Vec<f64> {
    let (h, rows) = read_probes(dir);
    let k = h
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {h:?}"));
    rows.iter().map(|r| r[k]).collect()
}

/// `max |a - b| / max |b|` of two series sampled at the same times.
fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "same probe times");
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-30);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// The time integral (trapezoid) of a series sampled every `dt`.
fn impulse(a: &[f64], dt: f64) -> f64 {
    a.windows(2).map(|w| 0.5 * (w[0] + w[1]) * dt).sum()
}

/// The coarse rubber gate (2.5 mm, the gate 2 particles thick) to 0.02 s:
/// 640 windows of one fluid step, the real SPH solid. The gate's tip displacement (the vector) with
/// the GPU fluid equals the CPU fluid's to 1e-4 of its peak (measured 1.4e-5), the water's load on the
/// gate (the fluid's wall-force probe on the structure particles) pointwise to 5e-2 of its peak
/// (measured 3e-3) and its impulse over the run to 1e-3 (measured 4e-5); the summaries name the
/// backend each ran on.
#[test]
fn gate_with_the_gpu_fluid_equals_the_cpu_fluid() {
    if !gpu_ready() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let common = [
        "--set",
        "fluid.dx=0.0025",
        "--set",
        "solid.dx=0.0025",
        "--end-time",
        "0.02",
        "--set",
        "probe_interval=0.0005",
    ];
    let (c, g) = (tmp.path().join("cpu"), tmp.path().join("gpu"));
    let sc = coupled(&case("rubber_gate_2d.toml"), &c, "cpu", &common);
    let sg = coupled(&case("rubber_gate_2d.toml"), &g, "gpu", &common);
    assert!(sg["windows"].as_u64().unwrap() >= 200, "{sg}");
    assert_eq!(sc["windows"], sg["windows"]);
    let b = |s: &serde_json::Value| s["fluid_backend"].as_str().unwrap_or("").to_string();
    assert!(b(&sc).starts_with("cpu"), "{}", b(&sc));
    assert!(b(&sg).starts_with("gpu"), "{}", b(&sg));
    // the tip's displacement vector (dy alone is ~1/200 of dx this early, so the vector's peak is
    // the scale of both)
    let tip = tip_difference(&g, &c, "gate_tip_dy");
    let (fg, fc) = (column(&g, "f_gate_x"), column(&c, "f_gate_x"));
    let f = max_rel(&fg, &fc);
    let (ig, ic) = (impulse(&fg, 0.0005), impulse(&fc, 0.0005));
    let i = (ig - ic).abs() / ic.abs();
    eprintln!(
        "gate, {} windows, GPU vs CPU: tip displacement {tip:.2e} (of its peak); load {f:.2e} (of peak), impulse {ic:.4e} vs {ig:.4e} N s/m ({i:.2e})",
        sg["windows"]
    );
    assert!(tip < 1e-4, "tip displacement: {tip:.2e}");
    assert!(f < 5e-2, "load: {f:.2e}");
    assert!(i < 1e-3, "impulse: {i:.2e}");
}

/// The 3D gate (`cases/rubber_gate_3d.toml`, the SOPHIA-FSI paper's case) at 5 mm, 225 windows to
/// 0.0125 s: the gate tip's motion with the GPU fluid equals the CPU fluid's to 1e-4 of its peak
/// (measured 3.1e-6; 2.3e-6 in the whole tank) and the load's impulse to 1e-3 (measured 4.2e-5;
/// 2.7e-5). Both backends run the tank cut
/// at x = 0.2 m instead of 0.605 m (at 0.0125 s the water is still behind the gate, x < 0.099 m): 16,048 wall
/// particles instead of 39,376, so lavapipe's run costs half.
#[test]
fn gate_3d_with_the_gpu_fluid_equals_the_cpu_fluid() {
    if !gpu_ready() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let common = [
        "--set",
        "fluid.dx=0.005",
        "--set",
        "solid.dx=0.005",
        "--end-time",
        "0.0125",
        "--set",
        "probe_interval=0.0005",
        "--set",
        "fluid.walls[0].max=[0.2, 0.05, 0.2]",
    ];
    let (c, g) = (tmp.path().join("cpu"), tmp.path().join("gpu"));
    coupled(&case("rubber_gate_3d.toml"), &c, "cpu", &common);
    let sg = coupled(&case("rubber_gate_3d.toml"), &g, "gpu", &common);
    assert!(sg["windows"].as_u64().unwrap() >= 200, "{sg}");
    let tip = tip_difference(&g, &c, "gate_tip_dz");
    let (fg, fc) = (column(&g, "f_gate_x"), column(&c, "f_gate_x"));
    let (ig, ic) = (impulse(&fg, 0.0005), impulse(&fc, 0.0005));
    let i = (ig - ic).abs() / ic.abs();
    eprintln!(
        "3D gate, {} windows, GPU vs CPU: tip displacement {tip:.2e} (of its peak); load impulse {ic:.4e} vs {ig:.4e} N s ({i:.2e})",
        sg["windows"]
    );
    assert!(tip < 1e-4, "tip displacement: {tip:.2e}");
    assert!(i < 1e-3, "impulse: {i:.2e}");
}

/// `max_t |d_a - d_b| / max_t |d_b|` of the gate tip's displacement vector (`gate_tip_dx` and the
/// vertical column `vertical`) in two runs' probes.
fn tip_difference(a: &Path, b: &Path, vertical: &str) -> f64 {
    let (ax, az) = (column(a, "gate_tip_dx"), column(a, vertical));
    let (bx, bz) = (column(b, "gate_tip_dx"), column(b, vertical));
    assert_eq!(ax.len(), bx.len(), "same probe times");
    let peak = bx
        .iter()
        .zip(&bz)
        .fold(0.0f64, |m, (x, z)| m.max(x.hypot(*z)));
    (0..bx.len())
        .map(|k| (ax[k] - bx[k]).hypot(az[k] - bz[k]))
        .fold(0.0, f64::max)
        / peak
}

/// A plate driven by `fake-solid` (prescribed sinusoidal motion, so no feedback) in a water column,
/// 300 windows: the load on it with the GPU fluid equals the CPU fluid's pointwise to 1e-4 of its
/// peak and in impulse to 1e-6 (measured 5e-6 and 8e-8), and the GPU's run repeats itself exactly
/// (the backend is deterministic: no atomics in any sum).
#[test]
fn fake_plate_with_the_gpu_fluid_equals_the_cpu_fluid() {
    if !gpu_ready() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("plate.toml");
    let dt = 1.0e-4;
    let end = 300.0 * dt;
    std::fs::write(
        &path,
        format!(
            r#"name = "gpu_fake_plate_2d"
dimension = 2
end_time = {end}
output_interval = {end}
probe_interval = {dt}

[coupling]
time_window = {dt}
solid_executable = "{fake}"

[fluid]
dx = 0.005
[[fluid.blocks]]
min = [0.0, 0.0]
max = [0.1, 0.1]
[[fluid.walls]]
min = [0.0, 0.0]
max = [0.3, 0.2]
[[fluid.probes]]
name = "f_plate_x"
kind = "wall-force"
axis = "x"
region = {{ min = [0.099, -0.001], max = [0.121, 0.151] }}

[solid]
dx = 0.005
[[solid.blocks]]
min = [0.1, 0.0]
max = [0.12, 0.15]

[fake_solid]
motion = "sinusoid"
amplitude = [0.004, 0.0]
frequency = 20.0
"#,
            fake = binary("fake-solid").display()
        ),
    )
    .unwrap();
    let (c, g, g2) = (
        tmp.path().join("cpu"),
        tmp.path().join("gpu"),
        tmp.path().join("gpu2"),
    );
    let s = coupled(&path, &c, "cpu", &[]);
    coupled(&path, &g, "gpu", &[]);
    coupled(&path, &g2, "gpu", &[]);
    assert_eq!(s["windows"], 300, "{s}");
    let (fg, fc) = (column(&g, "f_plate_x"), column(&c, "f_plate_x"));
    let f = max_rel(&fg, &fc);
    let (ig, ic) = (impulse(&fg, dt), impulse(&fc, dt));
    let i = (ig - ic).abs() / ic.abs();
    eprintln!(
        "fake plate, 300 windows, GPU vs CPU: load {f:.2e} (of peak {:.3} N/m), impulse {ic:.4e} vs {ig:.4e} N s/m ({i:.2e})",
        fc.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    );
    assert!(f < 1e-4, "load: {f:.2e}");
    assert!(i < 1e-6, "impulse: {i:.2e}");
    assert_eq!(
        std::fs::read(g.join("probes.csv")).unwrap(),
        std::fs::read(g2.join("probes.csv")).unwrap(),
        "two GPU runs differ"
    );
}

/// Checkpoint and restart with the GPU fluid, explicit and implicit: a coupled gate stopped at a
/// checkpoint at 2 ms and continued with `--restart latest` gives the same probes, byte for byte, as
/// the uninterrupted GPU run to 4 ms (the GPU resumes from the checkpoint's exact state; implicit: its
/// window snapshots are device copies, repeated windows bit-identical).
#[test]
fn gpu_coupled_restart_is_bit_identical() {
    if !gpu_ready() {
        return;
    }
    for scheme in ["serial-explicit", "serial-implicit"] {
        let tmp = tempfile::tempdir().unwrap();
        let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
        let sch = format!("coupling.scheme={scheme}");
        let common = [
            "--set",
            "fluid.dx=0.0025",
            "--set",
            "solid.dx=0.0025",
            "--checkpoint-every",
            "0.002",
            "--set",
            sch.as_str(),
            "--set",
            "coupling.time_window=6.25e-5",
        ];
        let with = |more: &[&'static str]| -> Vec<&str> {
            common.iter().copied().chain(more.iter().copied()).collect()
        };
        let gate = case("rubber_gate_2d.toml");
        let sa = coupled(&gate, &a, "gpu", &with(&["--end-time", "0.004"]));
        coupled(&gate, &b, "gpu", &with(&["--end-time", "0.002"]));
        let sb = coupled(
            &gate,
            &b,
            "gpu",
            &with(&["--end-time", "0.004", "--restart", "latest"]),
        );
        assert!(sb["restarted_from"].is_object(), "{sb}");
        for f in ["probes.csv", "fluid/probes.csv", "solid/probes.csv"] {
            assert_eq!(
                std::fs::read(a.join(f)).unwrap(),
                std::fs::read(b.join(f)).unwrap(),
                "{scheme}: {f} differs after the restart"
            );
        }
        if scheme == "serial-implicit" {
            assert_eq!(sa["iterations"]["total"], sb["iterations"]["total"]);
            assert!(
                sa["iterations"]["total"].as_u64().unwrap() > sa["windows"].as_u64().unwrap(),
                "windows were iterated: {}",
                sa["iterations"]
            );
        }
    }
}

/// `fluid.structure_region` (either backend; here the CPU's): a gate whose free end swings out of a
/// region drawn too tight stops the run with an error naming the key, the particle and the window,
/// and the coupler's summary says the fluid failed (the structure's cell list and the walls whose sums
/// follow it cover only the region, so going on would be wrong, not merely slow).
#[test]
fn structure_leaving_its_region_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("tight");
    let o = Command::new(binary("coupler"))
        .arg("run")
        .arg(case("rubber_gate_2d.toml"))
        .arg("--out")
        .arg(&out)
        .args([
            "--set",
            "fluid.dx=0.0025",
            "--set",
            "solid.dx=0.0025",
            "--end-time",
            "0.02",
            "--set",
            "fluid.structure_region={min=[0.09,-0.005],max=[0.1065,0.11]}",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success(), "the run should fail");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("has left fluid.structure_region")
            && err.contains("the fluid failed in window"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let s = read_summary(&out);
    assert!(
        s["status"].as_str().unwrap_or("").starts_with("failed"),
        "{s}"
    );
}
