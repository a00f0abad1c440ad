//! The stepping loop of a standalone run: adaptive steps that land exactly on probe and output times
//! (taken from integer counters, never summed), probes, outputs, the summary and plots.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context};
use sph_core::Real;
use spillway_infra::io::atomic::write_atomic;
use spillway_infra::io::plot::plot_probe_file;
use spillway_infra::io::progress::Progress;
use spillway_infra::io::reference::errors_against;

use crate::backend::{FluidBackend, MovingWalls, StepStats};
use crate::checkpoint::{self as ckpt, LoopState};
use crate::cpu::CpuFluid;
use crate::gpu::GpuFluid;
use crate::moving;
use crate::output::{Outputs, Summary};
use crate::physics::timestep::stable_dt;
use crate::probes::Probe;
use crate::setup::Setup;
use crate::state::StructureMotion;

/// Runs a checked case on the CPU backend, writing into `out`. Returns the summary (also written);
/// a run that fails mid-way still writes its summary, with the reason as status, and returns the error.
pub fn run_cpu<const D: usize>(
    setup: Setup<D>,
    source: &Path,
    out: &Path,
) -> anyhow::Result<Summary> {
    let backend = if setup.moving.is_empty() {
        CpuFluid::new(
            setup.params.clone(),
            setup.fluid.clone(),
            setup.walls.clone(),
            setup.domain,
        )
    } else {
        CpuFluid::with_structure(
            moving::standalone_params(&setup),
            setup.fluid.clone(),
            setup.walls.clone(),
            &moving::state_at(&setup.moving, 0.0),
            &[],
            setup.domain,
        )
    };
    run_with(backend, &setup, source, out, None)
}

/// Continues a checked case on the CPU backend from the checkpoint at `checkpoint` (already resolved),
/// appending to the outputs in `out`. Refused, touching no output, when the checkpoint is unreadable,
/// corrupt, of another format, or of a case with other physics.
pub fn restart_cpu<const D: usize>(
    setup: Setup<D>,
    source: &Path,
    out: &Path,
    checkpoint: &Path,
) -> anyhow::Result<Summary> {
    let r = read_for_restart(&setup, checkpoint)?;
    let n_m = moving::count(&setup.moving);
    let backend = if n_m == 0 {
        CpuFluid::restore(
            setup.params.clone(),
            r.fluid,
            r.walls,
            r.steps_since_reorder,
            setup.domain,
        )
    } else {
        CpuFluid::restore_with_structure(
            moving::standalone_params(&setup),
            r.fluid,
            r.walls,
            n_m,
            &[],
            r.steps_since_reorder,
            setup.domain,
        )
    };
    run_with(backend, &setup, source, out, Some(r.state))
}

/// Continues a checked case on the GPU backend from the checkpoint at `checkpoint` (as
/// [`restart_cpu`]; checkpoints of either backend hold the same state).
pub fn restart_gpu<const D: usize>(
    setup: Setup<D>,
    source: &Path,
    out: &Path,
    checkpoint: &Path,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
) -> anyhow::Result<Summary> {
    let r = read_for_restart(&setup, checkpoint)?;
    let n_m = moving::count(&setup.moving);
    let backend = if n_m == 0 {
        GpuFluid::restore(
            device,
            queue,
            setup.params.clone(),
            r.fluid,
            r.walls,
            r.steps_since_reorder,
            setup.domain,
        )?
    } else {
        GpuFluid::restore_with_structure(
            device,
            queue,
            moving::standalone_params(&setup),
            r.fluid,
            r.walls,
            &vec![1.0; n_m],
            r.steps_since_reorder,
            setup.domain,
        )?
    };
    run_with(backend, &setup, source, out, Some(r.state))
}

/// Runs a checked case on the GPU backend on `device`, writing into `out` (as [`run_cpu`]).
pub fn run_gpu<const D: usize>(
    setup: Setup<D>,
    source: &Path,
    out: &Path,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
) -> anyhow::Result<Summary> {
    let backend = if setup.moving.is_empty() {
        GpuFluid::new(
            device,
            queue,
            setup.params.clone(),
            setup.fluid.clone(),
            setup.walls.clone(),
            setup.domain,
        )?
    } else {
        GpuFluid::with_structure(
            device,
            queue,
            moving::standalone_params(&setup),
            setup.fluid.clone(),
            setup.walls.clone(),
            &moving::state_at(&setup.moving, 0.0),
            &vec![1.0; moving::count(&setup.moving)],
            setup.domain,
        )?
    };
    run_with(backend, &setup, source, out, None)
}

/// Reads and checks the checkpoint a restart of `setup` continues from.
fn read_for_restart<const D: usize>(
    setup: &Setup<D>,
    checkpoint: &Path,
) -> anyhow::Result<ckpt::Restored<D>> {
    let hash = ckpt::case_hash(&setup.case);
    let r = ckpt::read::<D>(
        checkpoint,
        &hash,
        setup.fluid.len(),
        setup.walls.len() + moving::count(&setup.moving),
    )?;
    spillway_infra::io::frame::check_standalone(
        &r.state,
        r.window,
        checkpoint,
        setup.case.end_time,
    )?;
    tracing::info!(
        "restarting from {} at t = {} s, step {}",
        checkpoint.display(),
        r.state.t,
        r.state.steps
    );
    Ok(r)
}

/// Runs `backend` (already holding the initial state of `setup`, or the restored state of `resume`,
/// its moving walls as its structure) to the case's end time.
pub fn run_with<const D: usize, B: MovingWalls<D>>(
    mut backend: B,
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    resume: Option<LoopState>,
) -> anyhow::Result<Summary> {
    let case = &setup.case;
    let params = &setup.params;
    let specs = case.fluid.probes.clone().unwrap_or_default();
    let probes = Probe::of_case(setup);
    let mut moved = StructureMotion::<D>::default();
    let names: Vec<String> = specs.iter().map(|p| p.name.clone()).collect();
    let resumed = resume.is_some();
    let (mut outputs, mut history_t, mut history, mut ls) = match resume {
        None => (
            Outputs::create(out, case, source, &names)?,
            Vec::new(),
            vec![Vec::new(); probes.len()],
            LoopState {
                dt_range: [f64::INFINITY, 0.0],
                ..Default::default()
            },
        ),
        Some(ls) => {
            let (o, t, v) = Outputs::resume(out, case, source, &names, ls.t)?;
            (o, t, v, ls)
        }
    };
    let hash = ckpt::case_hash(case);
    tracing::info!(
        "{}: {} fluid + {} wall particles, dx = {} m, h = {:.4e} m, c0 = {:.3} m/s, backend {}",
        case.name,
        setup.fluid.len(),
        setup.walls.len(),
        params.dx,
        params.h(),
        params.c0,
        backend.describe()
    );

    let end = case.end_time;
    let out_every = case.output_interval;
    let probe_every = case.probe_interval.unwrap_or(out_every);
    let ckpt_every = case.checkpoint_interval;
    let mut progress = Progress::new(end);
    let start = Instant::now();
    let mut step_time = 0.0f64;
    let mut stats = if resumed {
        StepStats {
            u_max: Real::from_bits(ls.extra.u_max_bits),
            a_max: Real::from_bits(ls.extra.a_max_bits),
        }
    } else {
        backend.stats()
    };
    let tol = 1e-9
        * probe_every
            .min(out_every)
            .min(ckpt_every.unwrap_or(f64::INFINITY));
    let ramp = case.numerics().gravity_ramp.unwrap_or(0.0);
    let fixed_dt = case.numerics().time_step;
    // SIGINT / SIGTERM end the run cleanly at the next step: a last output, the summary (status
    // "interrupted ...") and a non-zero exit, so nothing written so far is lost.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handler")?;
    }
    let result: anyhow::Result<()> = (|| {
        loop {
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                if ls.last_output != Some(ls.t) {
                    outputs.write_output(ls.t, &mut backend)?;
                    // off the output schedule: k_out (the schedule) stays, the file count goes on
                    ls.last_output = Some(ls.t);
                }
                save_checkpoint(&mut backend, out, &hash, &ls, stats)?;
                bail!("interrupted by a signal at step {}, t = {:.6} s; outputs up to here are intact", ls.steps, ls.t);
            }
            let next_probe = ls.k_probe as f64 * probe_every;
            let next_out = ls.k_out as f64 * out_every;
            if ls.t + tol >= next_probe {
                let values =
                    crate::probes::sample_from(&mut backend, &probes, params, &setup.domain, ls.t);
                outputs.write_probes(ls.t, &values)?;
                history_t.push(ls.t);
                for (h, v) in history.iter_mut().zip(&values) {
                    h.push(*v);
                }
                ls.k_probe += 1;
            }
            if ls.t + tol >= next_out {
                outputs.write_output(ls.t, &mut backend)?;
                ls.last_output = Some(ls.t);
                ls.k_out += 1;
            }
            if let Some(every) = ckpt_every {
                if ls.t + tol >= (ls.k_ckpt + 1) as f64 * every {
                    ls.k_ckpt += 1;
                    save_checkpoint(&mut backend, out, &hash, &ls, stats)?;
                }
            }
            if ls.t + tol >= end {
                break;
            }
            let next_event = (ls.k_probe as f64 * probe_every)
                .min(ls.k_out as f64 * out_every)
                .min(
                    ckpt_every
                        .map(|e| (ls.k_ckpt + 1) as f64 * e)
                        .unwrap_or(f64::INFINITY),
                )
                .min(end);
            let dt_stable = stable_dt(
                params.h(),
                params.c0,
                params.nu,
                params.cfl,
                stats.u_max,
                stats.a_max,
            ) as f64;
            let dt = match fixed_dt {
                Some(fixed) if fixed > dt_stable * (1.0 + 1e-6) => bail!(
                    "fluid.numerics.time_step = {fixed} s exceeds the stable step {dt_stable:.4e} s at step {}, t = {:.6} s",
                    ls.steps,
                    ls.t
                ),
                Some(fixed) => fixed,
                None => dt_stable,
            }
            .min(next_event - ls.t);
            if ramp > 0.0 && ls.t < ramp + dt {
                let s = ((ls.t + 0.5 * dt) / ramp).min(1.0);
                let factor = 0.5 * (1.0 + (std::f64::consts::PI * (s - 0.5)).sin());
                backend.set_gravity(params.gravity * factor as Real);
            }
            let t_new = if (next_event - ls.t - dt).abs() <= tol {
                next_event
            } else {
                ls.t + dt
            };
            let t0 = Instant::now();
            stats = if setup.moving.is_empty() {
                backend.step(dt as Real)
            } else {
                // the moving walls at their exact pose at the step's end
                moved.pos.clear();
                moved.vel.clear();
                moved.acc.clear();
                moving::append_state(&setup.moving, t_new, &mut moved);
                let (out, k) = moving::farthest_outside(&moved, &setup.domain);
                if out > 0.5 * params.dx as f64 {
                    bail!("moving wall particle {k} is at {:?} m at t = {t_new:.6} s, outside fluid.domain {:?} .. {:?} m: enlarge the domain; outputs up to the last one are intact", moved.pos[k].as_slice(), setup.domain.min.as_slice(), setup.domain.max.as_slice());
                }
                backend.begin_structure_window(&moved);
                backend.step_coupled(dt as Real, 0.0)
            };
            step_time += t0.elapsed().as_secs_f64();
            ls.steps += 1;
            ls.t = t_new;
            ls.dt_range = [ls.dt_range[0].min(dt), ls.dt_range[1].max(dt)];
            if let Some(e) = backend.failure() {
                bail!(
                    "{e:#} (at step {}, t = {:.6} s); outputs up to the last one are intact",
                    ls.steps,
                    ls.t
                );
            }
            if !(stats.u_max.is_finite() && stats.a_max.is_finite()) {
                bail!("the fluid state became non-finite at step {}, t = {:.6} s (speed {}, acceleration {}); outputs up to the last one are intact", ls.steps, ls.t, stats.u_max, stats.a_max);
            }
            progress.update(ls.t, ls.steps);
        }
        Ok(())
    })();
    progress.finish();

    // Summary, whatever happened.
    let status = match &result {
        Ok(()) => "completed".into(),
        Err(e) if stop.load(std::sync::atomic::Ordering::Relaxed) => format!("interrupted: {e}"),
        Err(e) => format!("failed: {e}"),
    };
    let rec = Record {
        specs,
        history_t,
        history,
        start,
        step_time,
    };
    let summary = write_summary(&mut backend, setup, &outputs, &rec, &ls, status, None);
    spillway_infra::cli::run_outcome(result, summary)
}

/// What a stepping loop recorded, for its summary.
pub(crate) struct Record {
    /// The probes' specs.
    pub specs: Vec<crate::case::ProbeSpec>,
    /// Probe sample times, s.
    pub history_t: Vec<f64>,
    /// Probe values, per probe.
    pub history: Vec<Vec<f64>>,
    /// When the loop started.
    pub start: Instant,
    /// Time spent in steps, s.
    pub step_time: f64,
}

/// Plots the probes against their references and writes `summary.json` (standalone and participant
/// runs alike); `coupling` holds a participant's interface timings.
pub(crate) fn write_summary<const D: usize, B: FluidBackend<D>>(
    backend: &mut B,
    setup: &Setup<D>,
    outputs: &Outputs,
    rec: &Record,
    ls: &LoopState,
    status: String,
    coupling: Option<serde_json::Value>,
) -> anyhow::Result<Summary> {
    let case = &setup.case;
    let params = &setup.params;
    let wall = rec.start.elapsed().as_secs_f64();
    let step_time = rec.step_time;
    let backend_name = backend.describe();
    let (fluid, walls) = backend.state();
    let inside = fluid
        .pos
        .iter()
        .filter(|x| setup.domain.contains(x, 0.0))
        .count();
    let max_dev = fluid
        .rho
        .iter()
        .map(|r| (*r / params.rho0 - 1.0).abs() as f64)
        .fold(0.0, f64::max);
    let mut probe_errors = std::collections::BTreeMap::new();
    for (k, spec) in rec.specs.iter().enumerate() {
        let refs = &setup.references[k];
        let specs_k = spec.references.as_deref().unwrap_or_default();
        let compare = errors_against(specs_k, refs, &rec.history_t, &rec.history[k]);
        if !compare.is_empty() {
            probe_errors.insert(spec.name.clone(), compare);
        }
        let unit = match spec.kind {
            crate::case::ProbeKind::Front | crate::case::ProbeKind::Elevation => "m",
            crate::case::ProbeKind::Pressure => "Pa",
            crate::case::ProbeKind::WallForce if D == 2 => "N/m",
            crate::case::ProbeKind::WallForce => "N",
        };
        plot_probe_file(
            outputs.dir(),
            &case.name,
            &spec.name,
            unit,
            &rec.history_t,
            &rec.history[k],
            refs,
        );
    }
    let total = (fluid.len() + walls.len()) as f64;
    let summary = Summary {
        case: case.name.clone(),
        status,
        solver: format!("fluid-solver {}", env!("CARGO_PKG_VERSION")),
        backend: backend_name,
        dimension: D,
        dx: params.dx as f64,
        h: params.h() as f64,
        c0: params.c0 as f64,
        particle_mass: params.mass as f64,
        fluid_particles: fluid.len(),
        wall_particles: walls.len(),
        steps: ls.steps,
        simulated_time: ls.t,
        wall_time_s: wall,
        step_time_s: step_time,
        particle_steps_per_second: total * ls.steps as f64 / step_time.max(1e-12),
        fluid_particle_steps_per_second: fluid.len() as f64 * ls.steps as f64
            / step_time.max(1e-12),
        dt_range: ls.dt_range,
        mass_error: (inside as f64 - fluid.len() as f64) / fluid.len().max(1) as f64,
        particles_outside_domain: fluid.len() - inside,
        max_density_deviation: max_dev,
        probe_errors,
        coupling,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    write_atomic(&outputs.dir().join("summary.json"), json.as_bytes())
        .context("writing summary.json")?;
    tracing::info!(
        "{}: {} steps to t = {:.4} s in {:.1} s ({:.3e} particle-steps/s), {} outputs in {}",
        case.name,
        ls.steps,
        ls.t,
        wall,
        summary.particle_steps_per_second,
        outputs.particle_outputs(),
        outputs.dir().display()
    );
    Ok(summary)
}

/// Writes a checkpoint of `backend`, the loop state `ls` and the maxima `stats` that set the next step
/// (skipped, with a warning, on a backend that
/// cannot be checkpointed exactly yet).
fn save_checkpoint<const D: usize, B: FluidBackend<D>>(
    backend: &mut B,
    out: &Path,
    hash: &str,
    ls: &LoopState,
    stats: StepStats,
) -> anyhow::Result<()> {
    let ls = &LoopState {
        extra: ckpt::Maxima {
            u_max_bits: stats.u_max.to_bits(),
            a_max_bits: stats.a_max.to_bits(),
        },
        ..ls.clone()
    };
    let Some(phase) = backend.reorder_phase() else {
        tracing::warn!(
            "checkpoints are not supported on the {} backend yet; none written",
            backend.describe()
        );
        return Ok(());
    };
    let (fluid, walls) = backend.state();
    let path = ckpt::write(out, hash, fluid, walls, phase, ls)?;
    tracing::info!("checkpoint {} at t = {} s", path.display(), ls.t);
    Ok(())
}

/// Runs (with `checkpoint`, continues) a checked case on the CPU fluid split among the ranks of
/// `comm`, this process being `comm.rank()` (`docs/ranks.md`): rank 0 runs the stepping loop and
/// writes every output (with `pieces`, each rank writes its piece of each particle output); the
/// other ranks do what it tells them. Returns rank 0's summary, `None` on the others.
pub fn run_ranks<const D: usize, C: crate::ranks::Comm>(
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    (checkpoint, pieces): (Option<&Path>, bool),
    comm: C,
) -> anyhow::Result<Option<Summary>> {
    use crate::ranks::driven::Driven;
    use crate::ranks::fluid::{RankFluid, REBALANCE_EVERY};
    let (rank, ranks) = (comm.rank(), comm.size());
    let params = moving::standalone_params(setup);
    let where_ = || format!("{}: rank {rank} of {ranks}", source.display());
    let (f, resume) = match checkpoint {
        Some(c) => {
            let r = read_for_restart(setup, c)?;
            let f = RankFluid::restore(
                comm,
                params,
                r.fluid,
                r.walls,
                (moving::count(&setup.moving), &[]),
                setup.domain,
                REBALANCE_EVERY,
            );
            (f.with_context(where_)?, Some(r.state))
        }
        None => {
            let f = RankFluid::with_structure(
                comm,
                params,
                crate::state::FluidState::at_rest(setup.fluid.clone(), setup.params.rho0),
                setup.walls.clone(),
                (&moving::state_at(&setup.moving, 0.0), &[]),
                setup.domain,
                REBALANCE_EVERY,
            );
            (f.with_context(where_)?, None)
        }
    };
    if rank == 0 {
        run_with(
            Driven::new(f).with_pieces(pieces),
            setup,
            source,
            out,
            resume,
        )
        .map(Some)
    } else {
        ignore_stop_signals()?;
        f.follow(&Probe::of_case(setup))
            .with_context(|| format!("rank {rank} of {ranks}"))?;
        Ok(None)
    }
}

/// On a rank other than 0: SIGINT and SIGTERM (a launcher's, which reach every process; the coupler
/// stopping a participant that is an MPI job) leave this rank running, so that rank 0 can end the run
/// cleanly: a last output and checkpoint, which need the others.
pub(crate) fn ignore_stop_signals() -> anyhow::Result<()> {
    let ignored = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, ignored.clone())
            .context("installing the signal handler")?;
    }
    Ok(())
}

/// Runs `rank(comm)` on `ranks` threads joined by a [`crate::ranks::threads::ThreadComm`], rank 0 on
/// this one (`--ranks N`: the decomposition checked without MPI); returns rank 0's summary, or rank 0's error, or the first other rank's (a panic
/// included).
pub fn on_thread_ranks(
    ranks: usize,
    rank: impl Fn(crate::ranks::threads::ThreadComm) -> anyhow::Result<Option<Summary>> + Sync,
) -> anyhow::Result<Summary> {
    if ranks == 0 {
        bail!("--ranks must be at least 1");
    }
    let mut group = crate::ranks::threads::ThreadComm::group(ranks).into_iter();
    let root = group.next().expect("one rank at least");
    let rank = &rank;
    std::thread::scope(|scope| {
        let followers: Vec<_> = group.map(|comm| scope.spawn(move || rank(comm))).collect();
        let result = rank(root);
        let mut first_failure = None;
        for (k, h) in followers.into_iter().enumerate() {
            let r = h
                .join()
                .unwrap_or_else(|_| Err(anyhow::anyhow!("rank {} panicked", k + 1)));
            if let Err(e) = r {
                first_failure.get_or_insert(e);
            }
        }
        match (result, first_failure) {
            (Ok(Some(s)), None) => Ok(s),
            (Ok(_), Some(e)) => Err(e),
            (Err(e), _) => Err(e),
            (Ok(None), None) => unreachable!("rank 0 returns its summary"),
        }
    })
}
