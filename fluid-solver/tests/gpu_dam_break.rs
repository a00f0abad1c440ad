//! The GPU backend on the 2D dam break (needs an adapter; prints `SKIPPED: no GPU adapter` without one
//! unless `SPILLWAY_REQUIRE_GPU=1`):
//! * a CPU and a GPU run from the same state stay within 0.01 dx of each other (max particle position
//!   difference, matched by id) over the first 200 steps at dx = 4 mm, with the default and the
//!   continuity density, and with shifting and the Riemann solver;
//! * the run on the GPU at dx = 4 mm (to 0.24 s, past the experiment's last point) meets the
//!   Koshizuka & Oka tolerance of the CPU test (`tests/dam_break_2d.rs`): surge front max relative
//!   error < 25 %, RMS < 15 %.

use crate::adapter;

use std::path::{Path, PathBuf};

use fluid_solver::backend::FluidBackend;
use fluid_solver::cpu::CpuFluid;
use fluid_solver::gpu::GpuFluid;
use fluid_solver::physics::timestep::stable_dt;
use fluid_solver::setup::{prepare, AnySetup};

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../cases")
        .join(name)
}

#[test]
fn cpu_and_gpu_agree_over_200_steps() {
    agree_over_200_steps(&[]);
}

/// The same with the continuity density, whose step order (density advanced before the drift) the
/// GPU mirrors.
#[test]
fn cpu_and_gpu_agree_over_200_steps_continuity() {
    agree_over_200_steps(&["fluid.numerics.density=continuity"]);
}

/// The same with delta-plus shifting and the low-dissipation Riemann solver over the continuity
/// density (docs/validation/riemann.md's best Buchner configuration): the shift's two extra stages
/// (the largest speed after the half kick, the shift with its free-surface tests) on the GPU.
#[test]
fn cpu_and_gpu_agree_over_200_steps_shifting_riemann() {
    agree_over_200_steps(&[
        "fluid.numerics.density=continuity",
        "fluid.numerics.shifting=\"delta-plus\"",
        "fluid.numerics.riemann=\"low-dissipation\"",
    ]);
}

fn agree_over_200_steps(extra: &[&str]) {
    let Some(g) = adapter::for_test() else { return };
    let mut set = vec!["fluid.dx=0.004".to_string()];
    set.extend(extra.iter().map(|s| s.to_string()));
    let AnySetup::D2(s) = prepare(&case("dam_break_2d.toml"), &set).unwrap() else {
        unreachable!()
    };
    let p = &s.params;
    let mut cpu = CpuFluid::new(p.clone(), s.fluid.clone(), s.walls.clone(), s.domain);
    let mut gpu = GpuFluid::new(
        &g.device,
        &g.queue,
        p.clone(),
        s.fluid.clone(),
        s.walls.clone(),
        s.domain,
    )
    .unwrap();
    eprintln!("backend: {}", gpu.describe());
    let n = s.fluid.len();
    let mut worst = 0.0f64;
    for step in 1..=200 {
        // Both take the CPU's step, so that the two runs see the same dt sequence.
        let st = cpu.stats();
        let dt = stable_dt(p.h(), p.c0, p.nu, p.cfl, st.u_max, st.a_max);
        let a = cpu.step(dt);
        let b = gpu.step(dt);
        assert!(
            (a.u_max - b.u_max).abs() <= 1e-3 * a.u_max.max(1e-3),
            "step {step}: u_max {} vs {}",
            a.u_max,
            b.u_max
        );
        if step % 50 == 0 {
            let (fc, _) = cpu.state();
            let mut by_id = vec![Default::default(); n];
            for (x, &id) in fc.pos.iter().zip(&fc.id) {
                by_id[id as usize] = *x;
            }
            let (fg, _) = gpu.state();
            let d = fg
                .pos
                .iter()
                .zip(&fg.id)
                .map(|(x, &id)| (x - by_id[id as usize]).norm() as f64)
                .fold(0.0, f64::max)
                / p.dx as f64;
            eprintln!("step {step}: max position difference {d:.3e} dx");
            worst = worst.max(d);
        }
    }
    assert!(worst < 0.01, "CPU and GPU differ by {worst} dx");
}

#[test]
fn gpu_dam_break_matches_koshizuka_oka() {
    if adapter::for_test().is_none() {
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("db");
    let res = std::process::Command::new(env!("CARGO_BIN_EXE_fluid-solver"))
        .args([
            "run",
            case("dam_break_2d.toml").to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "fluid.dx=0.004",
            "--backend",
            "gpu",
            // the experiment's last front point is at t = 0.2345 s: stopping at 0.24 s, with two
            // outputs, gives the full run's errors to every digit (measured on lavapipe, 84.7 ->
            // 66.5 s)
            "--end-time",
            "0.24",
            "--set",
            "output_interval=0.12",
        ])
        .output()
        .expect("spawn");
    assert!(
        res.status.success(),
        "fluid-solver failed:\n{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let backend = s["backend"].as_str().unwrap();
    assert!(backend.starts_with("gpu (wgpu, adapter"), "{backend}");
    let e = &s["probe_errors"]["front_x"][0];
    let (max, rms) = (
        e["max_rel_error"].as_f64().unwrap(),
        e["rms_rel_error"].as_f64().unwrap(),
    );
    eprintln!(
        "GPU dam break dx = 4 mm ({backend}): {} steps in {:.1} s, front error max {:.1}%, RMS {:.1}%",
        s["steps"],
        s["wall_time_s"].as_f64().unwrap(),
        100.0 * max,
        100.0 * rms
    );
    assert_eq!(e["points"], 7);
    assert!(max < 0.25, "max error {max}");
    assert!(rms < 0.15, "rms error {rms}");
    assert_eq!(s["mass_error"], 0.0);
}
