//! `solid-solver bench`: particle-steps per second of a case scaled to a target particle count.
//!
//! The case's `solid.dx` is scaled so that the particle count is close to the target, the solver is
//! built, `warmup` steps are taken, then `steps` steps are timed (no output, no probes).

use std::path::Path;
use std::time::Instant;

use anyhow::anyhow;
use serde::Serialize;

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
    /// Particles (clamped included: they are evaluated every step).
    pub particles: usize,
    /// Timed steps.
    pub steps: u64,
    /// Seconds for the timed steps.
    pub seconds: f64,
    /// Steps per second.
    pub steps_per_second: f64,
    /// `particles * steps / seconds`.
    pub particle_steps_per_second: f64,
    /// Mean rotation-extraction updates per particle and step.
    pub mean_rotation_iterations: f64,
    /// Worker threads.
    pub threads: usize,
}

/// Measures `case` scaled to about `target` particles.
pub fn bench_case(case: &Path, target: usize, warmup: u64, steps: u64) -> anyhow::Result<BenchRow> {
    let nominal = prepare(case, &[]).map_err(|e| anyhow!("{e}"))?;
    let (n0, dx0, dim) = match &nominal {
        AnySetup::D2(s) => (s.x0.len(), s.params.dx, 2),
        AnySetup::D3(s) => (s.x0.len(), s.params.dx, 3),
    };
    let dx = dx0 * (n0 as f64 / target as f64).powf(1.0 / dim as f64);
    let scaled = prepare(case, &[format!("solid.dx={dx:.6e}")]).map_err(|e| anyhow!("{e}"))?;
    Ok(match scaled {
        AnySetup::D2(s) => time_steps(&s, warmup, steps),
        AnySetup::D3(s) => time_steps(&s, warmup, steps),
    })
}

fn time_steps<const D: usize>(s: &Setup<D>, warmup: u64, steps: u64) -> BenchRow {
    let mut solid = s.solid();
    let mut u_max = solid.u_max();
    for _ in 0..warmup {
        u_max = solid.step(solid.params().stable_dt(u_max)).u_max;
    }
    let before = solid.rotation_stats();
    let t0 = Instant::now();
    for _ in 0..steps {
        u_max = solid.step(solid.params().stable_dt(u_max)).u_max;
    }
    let secs = t0.elapsed().as_secs_f64();
    let after = solid.rotation_stats();
    let evals = (after.evaluations - before.evaluations).max(1) as f64;
    let mean = (after.mean_iterations * after.evaluations as f64
        - before.mean_iterations * before.evaluations as f64)
        / evals;
    BenchRow {
        case: s.case.name.clone(),
        dimension: D,
        dx: s.params.dx,
        particles: solid.len(),
        steps,
        seconds: secs,
        steps_per_second: steps as f64 / secs,
        particle_steps_per_second: solid.len() as f64 * steps as f64 / secs,
        mean_rotation_iterations: mean,
        threads: rayon::current_num_threads(),
    }
}
