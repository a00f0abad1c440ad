//! `fluid-solver bench`: particle-steps per second of a case scaled to a target particle count.
//!
//! The case's `fluid.dx` is scaled so that the fluid particle count is close to the target, the solver
//! is built, `warmup` steps are taken, then `steps` steps are timed (no output, no probes). The count
//! that is reported is fluid plus wall particles (as DualSPHysics reports), with the fluid share beside it.

use std::path::Path;
use std::time::Instant;

use anyhow::anyhow;
use serde::Serialize;
use sph_core::Real;

use crate::backend::FluidBackend;
use crate::cpu::CpuFluid;
use crate::gpu::GpuFluid;
use crate::physics::timestep::stable_dt;
use crate::setup::{prepare, AnySetup, Setup};

/// One measured configuration.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// Case name.
    pub case: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Spacing used, m.
    pub dx: f64,
    /// Fluid particles.
    pub fluid: usize,
    /// Wall particles.
    pub walls: usize,
    /// Timed steps.
    pub steps: u64,
    /// Seconds for the timed steps.
    pub seconds: f64,
    /// Steps per second.
    pub steps_per_second: f64,
    /// `(fluid + walls) * steps / seconds`.
    pub particle_steps_per_second: f64,
    /// Backend.
    pub backend: String,
    /// Device buffer bytes per particle (fluid + walls), GPU backend only.
    pub gpu_bytes_per_particle: Option<f64>,
}

/// Measures `case` scaled to about `target_fluid` fluid particles, on the CPU, or on the GPU backend
/// when `gpu` gives a device and its queue.
pub fn bench_case(
    case: &Path,
    target_fluid: usize,
    warmup: u64,
    steps: u64,
    gpu: Option<(&wgpu::Device, &wgpu::Queue)>,
) -> anyhow::Result<BenchRow> {
    let nominal = prepare(case, &[]).map_err(|e| anyhow!("{e}"))?;
    let (n0, dx0, dim) = match &nominal {
        AnySetup::D2(s) => (s.fluid.len(), s.params.dx as f64, 2),
        AnySetup::D3(s) => (s.fluid.len(), s.params.dx as f64, 3),
    };
    let dx = dx0 * (n0 as f64 / target_fluid as f64).powf(1.0 / dim as f64);
    let scaled = prepare(case, &[format!("fluid.dx={dx:.6e}")]).map_err(|e| anyhow!("{e}"))?;
    match scaled {
        AnySetup::D2(s) => bench_setup(&s, warmup, steps, gpu),
        AnySetup::D3(s) => bench_setup(&s, warmup, steps, gpu),
    }
}

fn bench_setup<const D: usize>(
    s: &Setup<D>,
    warmup: u64,
    steps: u64,
    gpu: Option<(&wgpu::Device, &wgpu::Queue)>,
) -> anyhow::Result<BenchRow> {
    let p = &s.params;
    Ok(match gpu {
        None => time_steps(
            s,
            CpuFluid::new(p.clone(), s.fluid.clone(), s.walls.clone(), s.domain),
            warmup,
            steps,
            None,
        ),
        Some((device, queue)) => {
            let b = GpuFluid::new(
                device,
                queue,
                p.clone(),
                s.fluid.clone(),
                s.walls.clone(),
                s.domain,
            )?;
            let bytes = b.buffer_bytes() as f64 / (s.fluid.len() + s.walls.len()).max(1) as f64;
            time_steps(s, b, warmup, steps, Some(bytes))
        }
    })
}

fn time_steps<const D: usize, B: FluidBackend<D>>(
    s: &Setup<D>,
    mut b: B,
    warmup: u64,
    steps: u64,
    gpu_bytes_per_particle: Option<f64>,
) -> BenchRow {
    let p = &s.params;
    let mut stats = b.stats();
    let mut advance = |b: &mut B, n: u64| {
        for _ in 0..n {
            let dt = stable_dt(p.h(), p.c0, p.nu, p.cfl, stats.u_max, stats.a_max);
            stats = b.step(dt as Real);
        }
    };
    advance(&mut b, warmup);
    let t0 = Instant::now();
    advance(&mut b, steps);
    let secs = t0.elapsed().as_secs_f64();
    let total = (s.fluid.len() + s.walls.len()) as f64;
    BenchRow {
        case: s.case.name.clone(),
        dimension: D,
        dx: p.dx as f64,
        fluid: s.fluid.len(),
        walls: s.walls.len(),
        steps,
        seconds: secs,
        steps_per_second: steps as f64 / secs,
        particle_steps_per_second: total * steps as f64 / secs,
        backend: b.describe(),
        gpu_bytes_per_particle,
    }
}
