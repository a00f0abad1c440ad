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

/// One measured coupled configuration (`fluid-solver bench --coupled CASE`).
#[derive(Clone, Debug, Serialize)]
pub struct CoupledBenchRow {
    /// Case name.
    pub case: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Fluid spacing, m.
    pub dx: f64,
    /// Fluid particles.
    pub fluid: usize,
    /// Fixed wall particles.
    pub walls: usize,
    /// Structure particles (the case's `[[solid.blocks]]` filled at `solid.dx`).
    pub structure: usize,
    /// Timed windows.
    pub windows: u64,
    /// Fluid steps per window.
    pub steps_per_window: u64,
    /// Seconds per coupled step (the structure moved, its cell list and wall sums rebuilt).
    pub coupled_step_s: f64,
    /// Seconds per step with the structure left where it is (no per-step structure update).
    pub frozen_step_s: f64,
    /// Seconds per window of the structure's upload (on the GPU: staging it; the transfer itself
    /// falls in the window's first step) and the forces' computation and read-back.
    pub window_exchange_s: f64,
    /// The coupling's share of a window's time: `(coupled - frozen) * m + exchange` over
    /// `coupled * m + exchange`.
    pub coupling_share: f64,
    /// Backend.
    pub backend: String,
}

/// The case's `[[solid.blocks]]` filled at `solid.dx` (overridden by a `solid.dx=` in `set`), the
/// stand-in structure of [`bench_coupled`] (a real solid sends only its particles near the surface;
/// a thin gate is all surface).
fn structure_lattice<const D: usize>(
    case: &Path,
    set: &[String],
    fluid_dx: f64,
) -> anyhow::Result<(Vec<sph_core::Vect<D>>, f64)> {
    let text = std::fs::read_to_string(case)
        .map_err(|e| anyhow!("cannot read {}: {e}", case.display()))?;
    let v: toml::Table = toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", case.display()))?;
    let solid = v.get("solid").ok_or_else(|| {
        anyhow!(
            "{}: no [solid] section (bench --coupled needs a coupled case)",
            case.display()
        )
    })?;
    let dx = set
        .iter()
        .filter_map(|s| s.strip_prefix("solid.dx="))
        .next_back()
        .and_then(|x| x.parse::<f64>().ok())
        .or_else(|| solid.get("dx").and_then(|x| x.as_float()))
        .unwrap_or(fluid_dx);
    if !(dx.is_finite() && dx > 0.0 && dx <= fluid_dx * (1.0 + 1e-9)) {
        anyhow::bail!(
            "{}: solid.dx = {dx} m: must be positive and no coarser than fluid.dx = {fluid_dx} m",
            case.display()
        );
    }
    let corner = |b: &toml::Value, key: &str| -> anyhow::Result<sph_core::Vect<D>> {
        let a = b
            .get(key)
            .and_then(|x| x.as_array())
            .filter(|a| a.len() == D)
            .ok_or_else(|| {
                anyhow!(
                    "{}: solid.blocks[].{key} must have {D} numbers",
                    case.display()
                )
            })?;
        let mut v = sph_core::Vect::<D>::zeros();
        for d in 0..D {
            let x = a[d]
                .as_float()
                .or_else(|| a[d].as_integer().map(|i| i as f64))
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    anyhow!(
                        "{}: solid.blocks[].{key}[{d}] is not a finite number",
                        case.display()
                    )
                })?;
            v[d] = x as Real;
        }
        Ok(v)
    };
    let mut pts = Vec::new();
    for b in solid
        .get("blocks")
        .and_then(|b| b.as_array())
        .into_iter()
        .flatten()
    {
        let bx = sph_core::lattice::Aabb::new(corner(b, "min")?, corner(b, "max")?);
        let sites: f64 = (0..D)
            .map(|d| ((bx.max[d] - bx.min[d]) as f64 / dx).max(0.0))
            .product();
        // fifty million particles: far beyond any structure this bench is for
        if sites > 5.0e7 {
            anyhow::bail!(
                "{}: a solid block of {sites:.3e} lattice sites at solid.dx = {dx} m",
                case.display()
            );
        }
        pts.extend(sph_core::lattice::fill_box(&bx, dx as Real));
    }
    if pts.is_empty() {
        anyhow::bail!(
            "{}: no [[solid.blocks]] to stand in for the structure",
            case.display()
        );
    }
    Ok((pts, dx))
}

/// Measures the coupling's cost on the fluid side: the coupled case's fluid with its solid blocks as
/// structure particles moving slowly downstream, `windows` windows of `m` steps (after `warmup`
/// windows), against the same number of steps with the structure frozen.
pub fn bench_coupled(
    case: &Path,
    set: &[String],
    m: u64,
    warmup: u64,
    windows: u64,
    gpu: Option<(&wgpu::Device, &wgpu::Queue)>,
) -> anyhow::Result<CoupledBenchRow> {
    let setup = crate::setup::prepare_ignoring(case, set, crate::setup::OTHER_SECTIONS)
        .map_err(|e| anyhow!("{e}"))?;
    match setup {
        AnySetup::D2(s) => {
            let (x, dx_s) = structure_lattice::<2>(case, set, s.params.dx as f64)?;
            coupled_setup(&s, x, dx_s, m, warmup, windows, gpu)
        }
        AnySetup::D3(s) => {
            let (x, dx_s) = structure_lattice::<3>(case, set, s.params.dx as f64)?;
            coupled_setup(&s, x, dx_s, m, warmup, windows, gpu)
        }
    }
}

fn coupled_setup<const D: usize>(
    s: &Setup<D>,
    x: Vec<sph_core::Vect<D>>,
    dx_s: f64,
    m: u64,
    warmup: u64,
    windows: u64,
    gpu: Option<(&wgpu::Device, &wgpu::Queue)>,
) -> anyhow::Result<CoupledBenchRow> {
    let p = &s.params;
    let n = x.len();
    let mut v = sph_core::Vect::<D>::zeros();
    v[0] = 0.01; // m/s: slow, so the structure stays clear of the fluid's particles
    let motion = crate::state::StructureMotion {
        pos: x,
        vel: vec![v; n],
        acc: vec![sph_core::Vect::<D>::zeros(); n],
    };
    // each structure particle's mass scale, as the participant's (`mass_scales`) from its volume
    let volume = (dx_s as f32).powi(D as i32);
    let scale = crate::participant::mass_scales(p, &vec![volume; n])?;
    Ok(match gpu {
        None => time_coupled(
            s,
            CpuFluid::with_structure(
                p.clone(),
                s.fluid.clone(),
                s.walls.clone(),
                &motion,
                &scale,
                s.domain,
            ),
            &motion,
            m,
            warmup,
            windows,
        ),
        Some((device, queue)) => time_coupled(
            s,
            GpuFluid::with_structure(
                device,
                queue,
                p.clone(),
                s.fluid.clone(),
                s.walls.clone(),
                &motion,
                &scale,
                s.domain,
            )?,
            &motion,
            m,
            warmup,
            windows,
        ),
    })
}

fn time_coupled<const D: usize, B: crate::backend::CoupledFluid<D>>(
    s: &Setup<D>,
    mut b: B,
    motion: &crate::state::StructureMotion<D>,
    m: u64,
    warmup: u64,
    windows: u64,
) -> CoupledBenchRow {
    let p = &s.params;
    // the participant's window: the acoustic step at the weak-compressibility speed bound
    let dt_w = m as f64 * stable_dt(p.h(), p.c0, p.nu, p.cfl, 0.1 * p.c0, 0.0) as f64;
    let dt = (dt_w / m as f64) as Real;
    let mut base = motion.clone();
    let mut forces = Vec::new();
    let (mut step_s, mut exchange_s, mut frozen_s) = (0.0, 0.0, 0.0);
    // Timed windows alternate with as many frozen steps, in ten blocks, so that a slow drift of the
    // machine's speed (other jobs) falls on both alike.
    let blocks = windows.clamp(1, 10);
    let mut w = 0u64;
    for block in 0..=blocks {
        let count = if block == 0 {
            warmup
        } else {
            windows / blocks + u64::from(block <= windows % blocks)
        };
        for _ in 0..count {
            let t_n = (w as f64 * dt_w) as Real;
            w += 1;
            motion.predict(t_n, &mut base);
            let t0 = Instant::now();
            b.begin_structure_window(&base);
            let t1 = Instant::now();
            for k in 0..m {
                b.step_coupled(dt, (k + 1) as Real * dt);
            }
            let t2 = Instant::now();
            b.structure_forces(&mut forces);
            let t3 = Instant::now();
            if block > 0 {
                step_s += (t2 - t1).as_secs_f64();
                exchange_s += (t1 - t0).as_secs_f64() + (t3 - t2).as_secs_f64();
            }
        }
        if block > 0 {
            let t0 = Instant::now();
            for _ in 0..count * m {
                b.step(dt);
            }
            frozen_s += t0.elapsed().as_secs_f64();
        }
    }
    let frozen = frozen_s / (windows * m) as f64;
    let coupled = step_s / (windows * m) as f64;
    let exchange = exchange_s / windows as f64;
    let per_window = coupled * m as f64 + exchange;
    CoupledBenchRow {
        case: s.case.name.clone(),
        dimension: D,
        dx: p.dx as f64,
        fluid: s.fluid.len(),
        walls: s.walls.len(),
        structure: motion.len(),
        windows,
        steps_per_window: m,
        coupled_step_s: coupled,
        frozen_step_s: frozen,
        window_exchange_s: exchange,
        coupling_share: ((coupled - frozen) * m as f64 + exchange) / per_window,
        backend: b.describe(),
    }
}
