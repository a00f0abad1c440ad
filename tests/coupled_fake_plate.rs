//! The interface adds no error: the fake solid participant holding a plate still, through the real
//! shared-memory interface, gives the fluid the same result as a fluid-only run with that plate as a
//! fixed wall (issue 4: positions within 1e-5 m after 100 steps).

use std::path::Path;
use std::process::Command;

use spillway_infra::io::vtu::read_f32_array;
use spillway_tests::{binary, pvd_files, read_summary};

/// Fluid step and coupling window, s (below the stable step of this case, ~1.1e-4 s).
const DT: f64 = 1.0e-4;
const STEPS: u32 = 100;

/// A water column against a plate, as a coupled case with the plate played by `fake-solid`.
fn coupled_case(pressure: &str) -> String {
    let end = DT * STEPS as f64;
    format!(
        r#"name = "fake_plate_2d"
dimension = 2
end_time = {end}
output_interval = {end}
probe_interval = {end}

[coupling]
time_window = {DT}
solid_executable = "{fake}"

[fluid]
dx = 0.005
[fluid.numerics]
wall_pressure = "{wall}"
structure_pressure = "{structure}"
[[fluid.blocks]]
min = [0.0, 0.0]
max = [0.1, 0.1]
[[fluid.walls]]
min = [0.0, 0.0]
max = [0.3, 0.2]

[solid]
dx = 0.005
[[solid.blocks]]
min = [0.1, 0.0]
max = [0.12, 0.15]

[fake_solid]
motion = "fixed"
"#,
        fake = binary("fake-solid").display(),
        wall = pressure,
        structure = if pressure == "eos" { "paper" } else { pressure },
    )
}

/// The same fluid with the plate as a fixed wall block and the same fixed step.
fn fluid_only_case(pressure: &str) -> String {
    let end = DT * STEPS as f64;
    format!(
        r#"name = "wall_plate_2d"
dimension = 2
end_time = {end}
output_interval = {end}
probe_interval = {end}

[fluid]
dx = 0.005
[fluid.numerics]
time_step = {DT}
wall_pressure = "{pressure}"
[[fluid.blocks]]
min = [0.0, 0.0]
max = [0.1, 0.1]
[[fluid.walls]]
min = [0.0, 0.0]
max = [0.3, 0.2]
[[fluid.walls]]
kind = "solid"
min = [0.1, 0.0]
max = [0.12, 0.15]
"#
    )
}

/// Fluid positions of one output, by stable id.
fn fluid_by_id(last: &Path) -> Vec<[f32; 2]> {
    let pts = read_f32_array(last, "Points").unwrap();
    let ids: Vec<u32> = read_f32_array(last, "id")
        .unwrap()
        .iter()
        .map(|v| v.to_bits())
        .collect();
    let kinds: Vec<u32> = read_f32_array(last, "kind")
        .unwrap()
        .iter()
        .map(|v| v.to_bits())
        .collect();
    let n = kinds.iter().filter(|k| **k == 0).count();
    let mut out = vec![[f32::NAN; 2]; n];
    for k in 0..kinds.len() {
        if kinds[k] == 0 {
            out[ids[k] as usize] = [pts[3 * k], pts[3 * k + 1]];
        }
    }
    out
}

/// Both wall pressures: the fixed walls' `eos` against the structure's `paper` (the same formula), and
/// `adami` on both.
#[test]
fn fake_still_plate_equals_fixed_wall() {
    for pressure in ["eos", "adami"] {
        compare(pressure);
    }
}

fn compare(pressure: &str) {
    let dir = tempfile::tempdir().unwrap();
    let coupled = dir.path().join("coupled.toml");
    let alone = dir.path().join("alone.toml");
    std::fs::write(&coupled, coupled_case(pressure)).unwrap();
    std::fs::write(&alone, fluid_only_case(pressure)).unwrap();
    let out_c = dir.path().join("out_coupled");
    let out_a = dir.path().join("out_alone");
    let o = Command::new(binary("coupler"))
        .arg("run")
        .arg(&coupled)
        .arg("--out")
        .arg(&out_c)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "coupled run failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = Command::new(binary("fluid-solver"))
        .arg("run")
        .arg(&alone)
        .arg("--out")
        .arg(&out_a)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "fluid-only run failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let fs = read_summary(&out_c.join("fluid"));
    assert_eq!(fs["steps"], STEPS, "{fs}");
    assert_eq!(read_summary(&out_a)["steps"], STEPS);
    let files_a = pvd_files(&out_a.join("fluid.pvd"));
    let a = fluid_by_id(files_a.last().unwrap());
    let c = fluid_by_id(
        pvd_files(&out_c.join("fluid").join("fluid.pvd"))
            .last()
            .unwrap(),
    );
    assert_eq!(a.len(), c.len());
    let mut worst = 0.0f32;
    let mut moved = 0.0f32;
    let start = fluid_by_id(&files_a[0]);
    for k in 0..a.len() {
        let d = ((a[k][0] - c[k][0]).powi(2) + (a[k][1] - c[k][1]).powi(2)).sqrt();
        worst = worst.max(d);
        let m = ((a[k][0] - start[k][0]).powi(2) + (a[k][1] - start[k][1]).powi(2)).sqrt();
        moved = moved.max(m);
    }
    eprintln!(
        "{pressure}: after {STEPS} steps: largest difference {worst:e} m; largest displacement {moved:e} m"
    );
    assert!(worst < 1e-5, "coupled and fluid-only differ by {worst} m");
    assert!(
        moved > 1e-4,
        "the water hardly moved ({moved} m): the test would prove nothing"
    );
}
