//! The fluid as a participant of a coupled run (`fluid-solver participant`): the same stepping physics
//! as a standalone run, with the structure particles moved by the solid through the interface and the
//! fluid's force on them sent back.
//!
//! Time is the coupler's: window `n` spans `[n dt_w, (n+1) dt_w]`, both ends from integer counters.
//! Inside a window the fluid takes `m = ceil(dt_w / dt_stable)` equal steps (one, normally: the window
//! is the fluid's own stable step). Per window (data tags as in `docs/interface.md`):
//!
//! 1. read the solid's state tagged `n` (positions, velocities, accelerations at `t_n`);
//! 2. for each step, place the structure particles at `x_n + v_n tau + a_n tau^2 / 2`,
//!    `v_n + a_n tau` (`tau` = time since `t_n`; the solid's motion predicted over the window) and step;
//! 3. send the force on each structure particle from the state at `t_{n+1}`, tagged `n`
//!    (`serial-explicit`) or `n + 1` (`parallel-explicit`, which sent the forces of the initial state as
//!    tag 0 before the first window).
//!
//! Implicit schemes (`serial-implicit`, `parallel-implicit`): the solid's state at `t_n` is read as in
//! the explicit schemes (the accepted iteration's, relayed by the coupler); each iteration
//! reads the coupler's guess of the state at `t_{n+1}` (tag `n + 1`), moves the structure with the
//! velocity linear from the start's to the guess's ([`interpolate`]) and sends its forces tagged `n`; the coupler
//! then accepts the window or has it stepped again from a clone of the backend taken at its start
//! ([`coupler::Participant::iterate_window`]).

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use coupler::{Hello, Participant, Role, Scheme, WindowState};
use sph_core::grid::CellGrid;
use sph_core::{Real, Vect};

use crate::backend::{CoupledFluid, FluidBackend, StepStats};
use crate::checkpoint::{self as ckpt, LoopState};
use crate::cpu::CpuFluid;
use crate::gpu::GpuFluid;
use crate::moving;
use crate::output::{Outputs, Summary};
use crate::physics::timestep::stable_dt;
use crate::probes::Probe;
use crate::run::{write_summary, Record};
use crate::setup::Setup;
use crate::state::{FluidState, StructureMotion, WallState};

/// Floats per interface particle from the solid: position, velocity, acceleration (xyz each).
const SOLID_STRIDE: usize = 9;
/// How long to wait for the coupler's plan after the hello.
const OPEN_TIMEOUT: Duration = Duration::from_secs(120);

/// The window the fluid proposes: its acoustic step with the speed bound of weak compressibility
/// (`u_max <= c0 / 10`, the rule `c0` is chosen by), so that one fluid step per window stays stable
/// while the flow respects that bound.
pub fn proposed_window<const D: usize>(setup: &Setup<D>) -> f64 {
    let p = &setup.params;
    stable_dt(p.h(), p.c0, p.nu, p.cfl, 0.1 * p.c0, 0.0) as f64
}

/// What a participant's backend starts from (made once per run, so its variants' sizes do not matter).
#[allow(clippy::large_enum_variant)]
pub enum Start<const D: usize> {
    /// The case's initial particles, the structure at the solid's first state.
    Fresh {
        /// The structure at t = 0.
        motion: StructureMotion<D>,
        /// Each structure particle's mass scale ([`mass_scales`]).
        scale: Vec<Real>,
    },
    /// A checkpointed state (walls then structure), as saved.
    Restored {
        /// Fluid particles.
        fluid: FluidState<D>,
        /// Fixed walls then the structure.
        walls: WallState<D>,
        /// The reorder phase.
        phase: u32,
        /// Each structure particle's mass scale.
        scale: Vec<Real>,
        /// The checkpoint it was read from (the other ranks of a run on ranks read it too).
        from: std::path::PathBuf,
    },
}

/// Runs the fluid side of coupled run `run_id`, writing into `out`, on the CPU backend or, given a
/// device, on the GPU backend.
pub fn run_participant<const D: usize>(
    setup: Setup<D>,
    source: &Path,
    out: &Path,
    run_id: &str,
    restart: Option<&Path>,
    gpu: Option<(&wgpu::Device, &wgpu::Queue)>,
) -> anyhow::Result<Summary> {
    let hello = hello(&setup);
    let (params, fluid0, walls0, domain) =
        (&setup.params, &setup.fluid, &setup.walls, setup.domain);
    Participant::take_part(run_id, hello, OPEN_TIMEOUT, |iface, plan| match gpu {
        None => drive(&setup, source, out, iface, plan, restart, |start| {
            Ok(match start {
                Start::Fresh { motion, scale } => CpuFluid::with_structure(
                    params.clone(),
                    fluid0.clone(),
                    walls0.clone(),
                    &motion,
                    &scale,
                    domain,
                ),
                Start::Restored {
                    fluid,
                    walls,
                    phase,
                    scale,
                    ..
                } => {
                    let n_s = scale.len();
                    CpuFluid::restore_with_structure(
                        params.clone(),
                        fluid,
                        walls,
                        n_s,
                        &scale,
                        phase,
                        domain,
                    )
                }
            })
        }),
        Some((device, queue)) => {
            drive(
                &setup,
                source,
                out,
                iface,
                plan,
                restart,
                |start| match start {
                    Start::Fresh { motion, scale } => GpuFluid::with_structure(
                        device,
                        queue,
                        params.clone(),
                        fluid0.clone(),
                        walls0.clone(),
                        &motion,
                        &scale,
                        domain,
                    ),
                    Start::Restored {
                        fluid,
                        walls,
                        phase,
                        scale,
                        ..
                    } => GpuFluid::restore_with_structure(
                        device,
                        queue,
                        params.clone(),
                        fluid,
                        walls,
                        &scale,
                        phase,
                        domain,
                    ),
                },
            )
        }
    })
}

/// The hello of the fluid participant of `setup`.
fn hello<const D: usize>(setup: &Setup<D>) -> Hello {
    Hello {
        role: Role::Fluid,
        dimension: D as u32,
        interface_count: 0,
        ids_hash: 0,
        stable_dt: proposed_window(setup),
        pid: std::process::id(),
    }
}

/// Runs the fluid side of coupled run `run_id` on ranks (`docs/ranks.md`): rank 0 speaks
/// `docs/interface.md` to the coupler and writes every file, the run's loop driving the others
/// ([`crate::ranks::driven::Driven`]); the others receive the structure's start (or the checkpoint to
/// restart from) from rank 0, then follow it. With `pieces`, each rank writes its piece of each particle
/// output. Rank 0 returns the summary.
pub fn run_participant_ranks<const D: usize, C: crate::ranks::Comm>(
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    run_id: &str,
    (restart, pieces): (Option<&Path>, bool),
    comm: C,
) -> anyhow::Result<Option<Summary>> {
    use crate::ranks::coupled;
    let (rank, ranks) = (comm.rank(), comm.size());
    if rank != 0 {
        crate::run::ignore_stop_signals()?;
        coupled::follow_start(setup, comm).with_context(|| format!("rank {rank} of {ranks}"))?;
        return Ok(None);
    }
    // taken by the backend's start; dropped unused on return if the coupler never plans the run,
    // which ends the others' wait for the start (ranks as threads; under MPI the job is aborted)
    let mut comm = Some(comm);
    Participant::take_part(run_id, hello(setup), OPEN_TIMEOUT, |iface, plan| {
        drive(setup, source, out, iface, plan, restart, |start| {
            let comm = comm.take().expect("one start");
            Ok(coupled::send_start(setup, start, comm)?.with_pieces(pieces))
        })
    })
    .map(Some)
}

fn drive<const D: usize, B: CoupledFluid<D>>(
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    iface: &mut Participant,
    plan: &coupler::Plan,
    restart: Option<&Path>,
    make: impl FnOnce(Start<D>) -> anyhow::Result<B>,
) -> anyhow::Result<Summary> {
    let n_s = plan.interface_count as usize;
    let dt_w = plan.time_window;
    let first = plan.first_window;
    let case = &setup.case;
    let params = &setup.params;
    let hash = ckpt::case_hash(case);
    let specs = case.fluid.probes.clone().unwrap_or_default();
    let probes = Probe::of_case(setup);
    // Moving walls (prescribed motion) sit in the backend's structure before the solid's particles.
    let n_m = moving::count(&setup.moving);
    let names: Vec<String> = specs.iter().map(|p| p.name.clone()).collect();
    // A restart reads its checkpoint before touching any output, so a refused one leaves them as
    // they were.
    let restored = match coupler::restart_point(first, restart)? {
        None => None,
        Some((p, w)) => {
            let r = ckpt::read::<D>(p, &hash, setup.fluid.len(), setup.walls.len() + n_m + n_s)?;
            coupler::check_restart_window(p, r.window, w)?;
            Some((r, p.to_path_buf()))
        }
    };
    let mut buf = Vec::new();
    iface
        .read_volumes(&mut buf)
        .context("reading the solid's interface volumes")?;
    let scale: Vec<Real> = std::iter::repeat_n(1.0, n_m)
        .chain(mass_scales::<D>(params, &buf)?)
        .collect();
    iface
        .read(first, &mut buf)
        .context("reading the solid's state at the first window")?;
    let mut base = unpack::<D>(&buf, n_s)?;
    let (mut fluid, mut outputs, history_t, history, mut ls) = match restored {
        None => {
            check_overlap(setup, &base)?;
            let fluid = make(Start::Fresh {
                motion: with_moving(setup, 0.0, &base),
                scale,
            })?;
            let outputs = Outputs::create(out, case, source, &names)?;
            let ls = LoopState {
                dt_range: [f64::INFINITY, 0.0],
                ..Default::default()
            };
            (
                fluid,
                outputs,
                Vec::new(),
                vec![Vec::new(); probes.len()],
                ls,
            )
        }
        Some((r, from)) => {
            let fluid = make(Start::Restored {
                fluid: r.fluid,
                walls: r.walls,
                phase: r.steps_since_reorder,
                scale,
                from,
            })?;
            let (o, t, v) = Outputs::resume(out, case, source, &names, r.state.t)?;
            tracing::info!(
                "{}: fluid participant restarted from window {first} (t = {} s)",
                case.name,
                r.state.t
            );
            (fluid, o, t, v, r.state)
        }
    };
    let mut forces = Vec::new();
    let mut packed = Vec::new();
    let implicit = plan.scheme.is_implicit();
    tracing::info!("fluid backend: {}", fluid.describe());
    if plan.scheme == Scheme::ParallelExplicit {
        fluid.structure_forces(&mut forces);
        pack_forces(&forces[n_m..], &mut packed);
        iface.write(first, &packed)?;
    }
    let mut rec = Record {
        specs,
        history_t,
        history,
        start: Instant::now(),
        step_time: 0.0,
    };
    tracing::info!(
        "{}: fluid participant, {} fluid + {} wall + {} structure particles, window {:.4e} s, {} windows",
        case.name,
        setup.fluid.len(),
        setup.walls.len(),
        n_s,
        dt_w,
        plan.windows
    );
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handler")?;
    }
    let mut stats = if first > 0 {
        StepStats {
            u_max: Real::from_bits(ls.extra.u_max_bits),
            a_max: Real::from_bits(ls.extra.a_max_bits),
        }
    } else {
        fluid.stats()
    };
    let mut window_base = StructureMotion::<D>::default();
    let result: anyhow::Result<()> = (|| {
        if first == 0 {
            sample(&mut fluid, setup, &probes, &mut outputs, &mut rec, 0.0)?;
            write_output(&mut fluid, &mut outputs, &mut ls, 0.0)?;
        }
        for n in first..plan.windows {
            iface.begin_window_saving(n, |window| {
                save(&mut fluid, out, &hash, &mut ls, stats, window)
            })?;
            if n > first {
                // the solid's state at t_n (implicit schemes: of the accepted iteration, relayed)
                iface.read(n, &mut buf)?;
                base = unpack::<D>(&buf, n_s)?;
            }
            let t_n = n as f64 * dt_w;
            let dt_s = stable_dt(
                params.h(),
                params.c0,
                params.nu,
                params.cfl,
                stats.u_max,
                stats.a_max,
            ) as f64;
            let m = (dt_w / dt_s * (1.0 - 1e-9)).ceil().max(1.0) as u64;
            let dt = dt_w / m as f64;
            let tag = match plan.scheme {
                Scheme::SerialExplicit | Scheme::SerialImplicit | Scheme::ParallelImplicit => n,
                Scheme::ParallelExplicit => n + 1,
            };
            // Implicit schemes: every iteration restarts from the window's start (in memory) and
            // moves the structure between `base` and the coupler's guess of its end state.
            let mut win = Window {
                fluid: &mut fluid,
                ls: &mut ls,
                stats: &mut stats,
            };
            let mut end = None;
            iface.iterate_window(n, &mut win, |iface, w, _k| -> anyhow::Result<()> {
                if implicit {
                    iface.read(n + 1, &mut buf)?;
                    end = Some(unpack::<D>(&buf, n_s)?);
                }
                let t0 = Instant::now();
                let start = with_moving(setup, t_n, &base);
                match &end {
                    Some(e) => toward(
                        &start,
                        &with_moving(setup, t_n + dt_w, e),
                        dt_w as Real,
                        &mut window_base,
                    ),
                    None => window_base.clone_from(&start),
                }
                check_region(params, &window_base, dt_w as Real, n)?;
                w.fluid.begin_structure_window(&window_base);
                for s in 0..m {
                    let tau = (s + 1) as f64 * dt;
                    *w.stats = w.fluid.step_coupled(dt as Real, tau as Real);
                    w.ls.steps += 1;
                    w.ls.dt_range = [w.ls.dt_range[0].min(dt), w.ls.dt_range[1].max(dt)];
                    if !(w.stats.u_max.is_finite() && w.stats.a_max.is_finite()) {
                        bail!(
                            "the fluid state became non-finite in window {n} at t = {:.6} s (speed {}, acceleration {})",
                            t_n + tau,
                            w.stats.u_max,
                            w.stats.a_max
                        );
                    }
                }
                w.fluid.structure_forces(&mut forces);
                rec.step_time += t0.elapsed().as_secs_f64();
                pack_forces(&forces[n_m..], &mut packed);
                iface.write(tag, &packed)?;
                Ok(())
            })?;
            let done = n + 1;
            ls.t = done as f64 * dt_w;
            if done % plan.probe_every == 0 {
                sample(&mut fluid, setup, &probes, &mut outputs, &mut rec, ls.t)?;
            }
            if done % plan.output_every == 0 || done == plan.windows {
                let t = ls.t;
                write_output(&mut fluid, &mut outputs, &mut ls, t)?;
            }
            if plan.checkpoint_every > 0 && done % plan.checkpoint_every == 0 {
                save(&mut fluid, out, &hash, &mut ls, stats, done)?;
            }
            let next = stable_dt(
                params.h(),
                params.c0,
                params.nu,
                params.cfl,
                stats.u_max,
                stats.a_max,
            );
            iface.end_window(n, next as f64)?;
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                bail!(
                    "interrupted by a signal after window {n}, t = {:.6} s",
                    ls.t
                );
            }
        }
        Ok(())
    })();
    if result.is_err() {
        // a last output of the state reached, so the series ends where the run did
        let t = ls.t;
        let _ = write_output(&mut fluid, &mut outputs, &mut ls, t);
    }
    let status = match &result {
        Ok(()) => "completed".to_string(),
        Err(e) if stop.load(std::sync::atomic::Ordering::Relaxed) => format!("interrupted: {e:#}"),
        Err(e) => format!("failed: {e:#}"),
    };
    let t = iface.timings();
    let coupling = serde_json::json!({
        "role": "fluid",
        "scheme": plan.scheme,
        "time_window": dt_w,
        "windows": t.windows,
        "iterations": iface.iterations(),
        "structure_particles": n_s,
        "compute_s": rec.step_time,
        "wait_s": t.wait_s,
        "exchange_s": t.exchange_s,
    });
    let summary = write_summary(
        &mut fluid,
        setup,
        &outputs,
        &rec,
        &ls,
        status,
        Some(coupling),
    );
    spillway_infra::cli::run_outcome(result, summary)
}

/// What a window changes, for an implicit scheme's in-memory snapshot: the particles (the backend's
/// snapshot: a clone on the CPU, device-side copies on the GPU), the loop's counters and the maxima
/// that set the next step.
struct Window<'a, const D: usize, B: CoupledFluid<D>> {
    fluid: &'a mut B,
    ls: &'a mut LoopState,
    stats: &'a mut StepStats,
}

impl<const D: usize, B: CoupledFluid<D>> WindowState for Window<'_, D, B> {
    type Snapshot = (B::Snapshot, LoopState, StepStats);

    fn save_window(&mut self) -> Self::Snapshot {
        (self.fluid.save_snapshot(), self.ls.clone(), *self.stats)
    }

    fn restore_window(&mut self, s: &Self::Snapshot) {
        self.fluid.restore_snapshot(&s.0);
        self.ls.clone_from(&s.1);
        *self.stats = s.2;
    }
}

/// The checkpoint of window boundary `window` (`fluid_w<window>.ckpt`): the state now, the loop's
/// counters and the maxima that set the next step.
fn save<const D: usize, B: FluidBackend<D>>(
    fluid: &mut B,
    out: &Path,
    hash: &str,
    ls: &mut LoopState,
    stats: StepStats,
    window: u64,
) -> anyhow::Result<()> {
    ls.extra.u_max_bits = stats.u_max.to_bits();
    ls.extra.a_max_bits = stats.a_max.to_bits();
    let phase = fluid
        .reorder_phase()
        .context("this fluid backend cannot be checkpointed exactly")?;
    let (f, w) = fluid.state();
    let path = ckpt::write_named(out, Some(window), hash, f, w, phase, ls)?;
    tracing::debug!("checkpoint {} at window {window}", path.display());
    Ok(())
}

/// Probes at time `t`.
fn sample<const D: usize, B: FluidBackend<D>>(
    fluid: &mut B,
    setup: &Setup<D>,
    probes: &[Probe<D>],
    outputs: &mut Outputs,
    rec: &mut Record,
    t: f64,
) -> anyhow::Result<()> {
    let values = crate::probes::sample_from(fluid, probes, &setup.params, &setup.domain, t);
    outputs.write_probes(t, &values)?;
    rec.history_t.push(t);
    for (h, v) in rec.history.iter_mut().zip(&values) {
        h.push(*v);
    }
    Ok(())
}

/// A particle output at time `t`, unless one was written there already.
fn write_output<const D: usize, B: FluidBackend<D>>(
    fluid: &mut B,
    outputs: &mut Outputs,
    ls: &mut LoopState,
    t: f64,
) -> anyhow::Result<()> {
    if ls.last_output == Some(t) {
        return Ok(());
    }
    outputs.write_output(t, fluid)?;
    ls.last_output = Some(t);
    ls.k_out += 1;
    Ok(())
}

/// Each structure particle's mass over the fluid's, `V_s / dx^d`, from the solid's volumes; 1 exactly
/// where a volume equals the fluid's `dx^d` to 1e-5 (one lattice for both sides, sent in f32).
/// Refuses what the fluid cannot honour: a non-positive volume, a solid coarser than the fluid (its
/// particles would leave gaps the fluid leaks through), and the summation/EOS structure pressure
/// (`structure_pressure = "paper"`) with unequal spacings (a structure particle's summation density
/// over a lattice not the fluid's is not `rho0` at rest).
pub fn mass_scales<const D: usize>(
    params: &crate::physics::params::FluidParams<D>,
    volumes: &[f32],
) -> anyhow::Result<Vec<Real>> {
    let v_f = (params.dx as f64).powi(D as i32);
    let mut out = Vec::with_capacity(volumes.len());
    for (k, &v) in volumes.iter().enumerate() {
        if !(v.is_finite() && v > 0.0) {
            bail!("the solid sent interface particle {k} with volume {v} (must be positive)");
        }
        let s = v as f64 / v_f;
        if s > 1.0 + 1e-5 {
            bail!(
                "the solid's interface particle {k} has volume {v:.4e} m^{D}, more than the fluid's \
                 dx^{D} = {v_f:.4e}: the solid must be no coarser than the fluid (solid.dx <= fluid.dx)"
            );
        }
        out.push(if (s - 1.0).abs() <= 1e-5 {
            1.0
        } else {
            s as Real
        });
    }
    if params.structure_pressure == crate::case::StructurePressure::Paper
        && out.iter().any(|&s| s != 1.0)
    {
        bail!(
            "fluid.numerics.structure_pressure = \"paper\" (summation density and EOS on the \
             structure) needs the solid at the fluid's spacing (solid.dx = fluid.dx); with unequal \
             spacings use \"adami\" (the default)"
        );
    }
    if let Some(&s) = out.iter().find(|&&s| s != 1.0) {
        let ratio = s.powf(-1.0 / D as Real);
        tracing::info!(
            "structure particles: volume {:.4} of the fluid's (spacing ratio fluid/solid {:.3})",
            s,
            ratio
        );
    }
    Ok(out)
}

/// The backend's structure at time `t`: the moving walls at their pose then, followed by the solid's
/// particles `solid`. Within a window the moving walls follow the same second-order expansion from the
/// window's start as the solid (`x + v tau + a tau^2 / 2`; implicit schemes: the velocity linear to
/// their exact end velocity): for a coupling window `dt_w` its position error is at most
/// `|jerk| dt_w^3 / 6` (SPHERIC 19's cubic gate lift, `|jerk| = 1711 m/s^3`, at `dt_w = 1e-4 s`:
/// 3e-10 m).
fn with_moving<const D: usize>(
    setup: &Setup<D>,
    t: f64,
    solid: &StructureMotion<D>,
) -> StructureMotion<D> {
    let mut m = moving::state_at(&setup.moving, t);
    m.pos.extend_from_slice(&solid.pos);
    m.vel.extend_from_slice(&solid.vel);
    m.acc.extend_from_slice(&solid.acc);
    m
}

/// The solid's interface array as structure motion (z dropped in 2D).
fn unpack<const D: usize>(buf: &[f32], n: usize) -> anyhow::Result<StructureMotion<D>> {
    if buf.len() != SOLID_STRIDE * n {
        bail!(
            "the solid sent {} floats for {n} interface particles (expected {})",
            buf.len(),
            SOLID_STRIDE * n
        );
    }
    let v = |k: usize, o: usize| Vect::<D>::from_fn(|d, _| buf[SOLID_STRIDE * k + o + d]);
    Ok(StructureMotion {
        pos: (0..n).map(|k| v(k, 0)).collect(),
        vel: (0..n).map(|k| v(k, 3)).collect(),
        acc: (0..n).map(|k| v(k, 6)).collect(),
    })
}

/// Forces as the interface's xyz triples.
fn pack_forces<const D: usize>(forces: &[Vect<D>], out: &mut Vec<f32>) {
    out.clear();
    for f in forces {
        out.extend_from_slice(&sph_core::to_xyz(f));
    }
}

/// The motion over a window of length `dt_w` from the state `a` at its start to the velocity of `b`
/// at its end (implicit schemes), as the state at the start that [`StructureMotion::predict`] moves:
/// `a`'s positions and velocities, the acceleration `(v_b - v_a) / dt_w`, so the velocity is linear
/// from `v_a` to `v_b` and the position its integral `x_a + v_a tau + (v_b - v_a) tau^2 / (2 dt_w)`.
/// Only the end velocities are iterated (their f32 rounding, unlike the positions', is far below what
/// the wall pressure's acceleration resolves); `b`'s position and acceleration are not used. With `b`
/// the constant-acceleration prediction from `a` it is `a`'s own motion.
fn toward<const D: usize>(
    a: &StructureMotion<D>,
    b: &StructureMotion<D>,
    dt_w: Real,
    out: &mut StructureMotion<D>,
) {
    out.pos.clone_from(&a.pos);
    out.vel.clone_from(&a.vel);
    out.acc.clear();
    out.acc
        .extend(a.vel.iter().zip(&b.vel).map(|(va, vb)| (vb - va) / dt_w));
}

/// Refuses window `n` if its structure starts outside `fluid.structure_region` or its motion from
/// `start` would end more than a kernel support outside it (the structure's cell list covers the
/// region, and only the fixed walls within two supports of it have wall sums that follow the
/// structure; implicit schemes: the coupler's guess of the end velocities sets the motion).
fn check_region<const D: usize>(
    params: &crate::physics::params::FluidParams<D>,
    start: &StructureMotion<D>,
    dt_w: Real,
    n: u64,
) -> anyhow::Result<()> {
    let Some(r) = &params.structure_region else {
        return Ok(());
    };
    let outside = |m: &StructureMotion<D>, b: &sph_core::lattice::Aabb<D>| {
        m.pos
            .iter()
            .enumerate()
            .find(|(_, x)| !b.contains(x, 0.0))
            .map(|(k, x)| (k, *x))
    };
    if let Some((k, x)) = outside(start, r) {
        bail!(
            "structure particle {k} at {:?} m has left fluid.structure_region {:?} .. {:?} m at the start of window {n}: enlarge the region (or remove the key: the whole domain)",
            x.as_slice(),
            r.min.as_slice(),
            r.max.as_slice()
        );
    }
    let mut end = StructureMotion::default();
    start.predict(dt_w, &mut end);
    if let Some((k, x)) = outside(&end, &r.grown(params.kernel.support())) {
        bail!(
            "structure particle {k} would end window {n} at {:?} m, more than a kernel support outside fluid.structure_region {:?} .. {:?} m: enlarge the region (or remove the key: the whole domain)",
            x.as_slice(),
            r.min.as_slice(),
            r.max.as_slice()
        );
    }
    Ok(())
}

/// Refuses a structure that sits on fluid particles (closer than half a spacing) or outside the grid.
fn check_overlap<const D: usize>(
    setup: &Setup<D>,
    motion: &StructureMotion<D>,
) -> anyhow::Result<()> {
    let dx = setup.params.dx;
    if let Some(x) = motion.pos.iter().find(|x| !setup.domain.contains(x, 0.0)) {
        bail!(
            "a structure particle at {:?} m lies outside the fluid's domain {:?} .. {:?} m (fluid.domain)",
            x.as_slice(),
            setup.domain.min.as_slice(),
            setup.domain.max.as_slice()
        );
    }
    let mut grid = CellGrid::with_reach(setup.domain.min, setup.domain.max, dx, 1);
    grid.build(&setup.fluid);
    let mut overlaps = 0usize;
    let mut first = None;
    for x in &motion.pos {
        grid.for_each_candidate(x, |i| {
            if (setup.fluid[i] - x).norm() < 0.5 * dx {
                overlaps += 1;
                first.get_or_insert(*x);
            }
        });
    }
    if let Some(x) = first {
        bail!(
            "{overlaps} fluid particles lie within dx/2 of structure particles (first near {:?} m): the solid's blocks overlap [[fluid.blocks]]",
            x.as_slice()
        );
    }
    Ok(())
}
