//! `fem-solid bench`: implicit steps per second of a case at several element sizes.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::run::build_solid;
use crate::setup::{prepare, AnyFem, FemSetup};

/// One measured size.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// Case name.
    pub case: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Element order.
    pub order: u32,
    /// Target element size, m.
    pub element_size: f64,
    /// Elements.
    pub elements: usize,
    /// Free dofs.
    pub free_dofs: usize,
    /// Time step, s.
    pub time_step: f64,
    /// Steps per second.
    pub steps_per_second: f64,
    /// Newton iterations per step.
    pub newton_mean: f64,
    /// Rayon threads.
    pub threads: usize,
}

/// Times `steps` steps (after `warmup`) of `case` with `solid.fem.element_size = h` and any `set`.
pub fn bench_case(
    case: &Path,
    h: f64,
    set: &[String],
    warmup: u64,
    steps: u64,
) -> anyhow::Result<BenchRow> {
    let mut o = set.to_vec();
    o.push(format!("solid.fem.element_size={h}"));
    let s =
        prepare(case, &o, solid_core::setup::OTHER_SECTIONS).map_err(|e| anyhow::anyhow!("{e}"))?;
    match &s {
        AnyFem::D2(s) => one(s, warmup, steps),
        AnyFem::D3(s) => one(s, warmup, steps),
    }
}

fn one<const D: usize>(s: &FemSetup<D>, warmup: u64, steps: u64) -> anyhow::Result<BenchRow> {
    let dt = s.fem.time_step.unwrap();
    let mut solid = build_solid(s)?;
    for _ in 0..warmup {
        solid.step(dt)?;
    }
    let before = solid.newton_total;
    let t0 = Instant::now();
    for _ in 0..steps {
        solid.step(dt)?;
    }
    let el = t0.elapsed().as_secs_f64();
    Ok(BenchRow {
        case: s.base.case.name.clone(),
        dimension: D,
        order: s.fem.order.unwrap(),
        element_size: s.fem.element_size.unwrap(),
        elements: solid.mesh().elements.len(),
        free_dofs: solid.free_dofs(),
        time_step: dt,
        steps_per_second: steps as f64 / el.max(1e-12),
        newton_mean: (solid.newton_total - before) as f64 / steps.max(1) as f64,
        threads: rayon::current_num_threads(),
    })
}
