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
}

/// Measures `case` scaled to about `target_fluid` fluid particles.
pub fn bench_case(
    case: &Path,
    target_fluid: usize,
    warmup: u64,
    steps: u64,
) -> anyhow::Result<BenchRow> {
    let nominal = prepare(case, &[]).map_err(|e| anyhow!("{e}"))?;
    let (n0, dx0, dim) = match &nominal {
        AnySetup::D2(s) => (s.fluid.len(), s.params.dx as f64, 2),
        AnySetup::D3(s) => (s.fluid.len(), s.params.dx as f64, 3),
    };
    let dx = dx0 * (n0 as f64 / target_fluid as f64).powf(1.0 / dim as f64);
    let scaled = prepare(case, &[format!("fluid.dx={dx:.6e}")]).map_err(|e| anyhow!("{e}"))?;
    Ok(match scaled {
        AnySetup::D2(s) => time_steps(&s, warmup, steps),
        AnySetup::D3(s) => time_steps(&s, warmup, steps),
    })
}

fn time_steps<const D: usize>(s: &Setup<D>, warmup: u64, steps: u64) -> BenchRow {
    let p = &s.params;
    let mut b = CpuFluid::new(p.clone(), s.fluid.clone(), s.walls.clone(), s.domain);
    let mut stats = b.stats();
    let mut advance = |b: &mut CpuFluid<D>, n: u64| {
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
    }
}
