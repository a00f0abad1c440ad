//! The 3D code path through the real binary: a short, coarse clamped plate under gravity runs, writes
//! its outputs and starts to sag (downward, -z), with no motion across the width (y) beyond round-off
//! (the case is symmetric in y).

use crate::common;

use std::process::Command;

const CASE: &str = r#"name = "plate_3d"
dimension = 3
end_time = 0.004
output_interval = 0.002
probe_interval = 0.0005

[solid]
dx = 0.005
density = 1000.0
bulk_modulus = 3.252e6
shear_modulus = 7.156e5

[[solid.blocks]]
min = [-0.02, 0.0, -0.01]
max = [0.1, 0.025, 0.01]

[[solid.clamps]]
min = [-0.02, 0.0, -0.01]
max = [0.0, 0.025, 0.01]

[[solid.probes]]
name = "tip_dz"
kind = "displacement"
point = [0.1, 0.0125, 0.0]
component = "z"

[[solid.probes]]
name = "tip_dy"
kind = "displacement"
point = [0.1, 0.0125, 0.0]
component = "y"
"#;

#[test]
fn three_d_plate_sags() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("plate_3d.toml");
    std::fs::write(&case, CASE).unwrap();
    let out = dir.path().join("out");
    let r = Command::new(env!("CARGO_BIN_EXE_solid-solver"))
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (header, rows) = common::read_probes(&out);
    assert_eq!(header, ["t", "tip_dz", "tip_dy"]);
    let last = rows.last().unwrap();
    // Free fall for t = 4 ms is g t^2 / 2 = 78.48 um: so early (the first bending period is about 0.06 s) the
    // tip falls almost freely, held back only by the clamp's bending wave; never faster.
    let free_fall = 0.5 * 9.81 * 0.004f64.powi(2);
    assert!(
        last[1] < -0.5 * free_fall && last[1] > -free_fall,
        "tip dz {}",
        last[1]
    );
    eprintln!("tip dz {:.3e} m, dy {:.3e} m", last[1], last[2]);
    assert!(last[2].abs() < 1e-12, "tip dy {}", last[2]);
    assert!(out.join("solid/solid_00002.vtu").exists());
    // Mueller et al.'s iteration (3D) converged in every evaluation, within the default max_iter of 20
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rot = &s["rotation"];
    eprintln!("rotation: {rot}");
    assert!(rot["max_iterations"].as_u64().unwrap() <= 20, "{rot}");
    assert!(rot["mean_iterations"].as_f64().unwrap() > 0.0, "{rot}");
    assert_eq!(rot["evaluations_at_limit"].as_u64().unwrap(), 0, "{rot}");
}
