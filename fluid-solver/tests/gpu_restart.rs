//! Checkpoint and restart on the GPU backend (needs an adapter; prints `SKIPPED: no GPU adapter` without
//! one unless `SPILLWAY_REQUIRE_GPU=1`). On the 2D dam break at dx = 4 mm: 100 GPU steps, a checkpoint
//! written from the downloaded state and read back through the checkpoint file, then 100 more steps of
//! (a) the original GPU run, (b) a GPU run restored from the file, (c) a CPU run restored from the same
//! file, all with the same step sequence. The restored GPU run continues the original exactly, and the
//! CPU restart agrees with the GPU restart within the CPU-GPU tolerance of `gpu_dam_break.rs` (0.01 dx).

use crate::adapter;

use std::path::{Path, PathBuf};

use fluid_solver::backend::FluidBackend;
use fluid_solver::checkpoint::{self as ckpt, LoopState};
use fluid_solver::cpu::CpuFluid;
use fluid_solver::gpu::GpuFluid;
use fluid_solver::physics::timestep::stable_dt;
use fluid_solver::setup::{prepare, AnySetup};
use fluid_solver::state::FluidState;

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../cases")
        .join(name)
}

/// Positions by stable id.
fn by_id(f: &FluidState<2>) -> Vec<sph_core::Vect<2>> {
    let mut out = vec![Default::default(); f.len()];
    for (x, &id) in f.pos.iter().zip(&f.id) {
        out[id as usize] = *x;
    }
    out
}

fn max_diff(a: &[sph_core::Vect<2>], b: &[sph_core::Vect<2>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm() as f64)
        .fold(0.0, f64::max)
}

#[test]
fn gpu_restart_continues_the_run_and_agrees_with_the_cpu_restart() {
    let Some(g) = adapter::for_test() else { return };
    let set = vec!["fluid.dx=0.004".to_string()];
    let AnySetup::D2(s) = prepare(&case("dam_break_2d.toml"), &set).unwrap() else {
        unreachable!()
    };
    let p = &s.params;
    let mut gpu = GpuFluid::new(
        &g.device,
        &g.queue,
        p.clone(),
        s.fluid.clone(),
        s.walls.clone(),
        s.domain,
    )
    .unwrap();
    let dt_of = |b: &dyn Fn() -> fluid_solver::backend::StepStats| {
        let st = b();
        stable_dt(p.h(), p.c0, p.nu, p.cfl, st.u_max, st.a_max)
    };
    for _ in 0..100 {
        let dt = dt_of(&|| gpu.stats());
        gpu.step(dt);
    }
    let dir = tempfile::tempdir().unwrap();
    let hash = ckpt::case_hash(&s.case);
    let phase = gpu.reorder_phase().expect("the GPU backend checkpoints");
    let (f, w) = gpu.state();
    let path = ckpt::write(dir.path(), &hash, f, w, phase, &LoopState::default()).unwrap();
    let r = ckpt::read::<2>(&path, &hash, s.fluid.len(), s.walls.len()).unwrap();
    let mut gpu2 = GpuFluid::restore(
        &g.device,
        &g.queue,
        p.clone(),
        r.fluid.clone(),
        r.walls.clone(),
        r.steps_since_reorder,
        s.domain,
    )
    .unwrap();
    let mut cpu2 = CpuFluid::restore(p.clone(), r.fluid, r.walls, r.steps_since_reorder, s.domain);
    for _ in 0..100 {
        let dt = dt_of(&|| gpu.stats());
        gpu.step(dt);
        gpu2.step(dt);
        cpu2.step(dt);
    }
    let a = by_id(gpu.state().0);
    let b = by_id(gpu2.state().0);
    let c = by_id(cpu2.state().0);
    let dx = p.dx as f64;
    let restart = max_diff(&a, &b) / dx;
    let backends = max_diff(&b, &c) / dx;
    eprintln!(
        "after 100 + 100 steps: GPU restart vs GPU uninterrupted {restart:.3e} dx; CPU restart vs GPU restart {backends:.3e} dx"
    );
    assert_eq!(
        restart, 0.0,
        "the GPU restart departs from the run it continues"
    );
    assert!(
        backends < 0.01,
        "CPU and GPU restarts differ by {backends} dx"
    );
}
