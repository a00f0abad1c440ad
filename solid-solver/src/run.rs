//! The standalone loop: steps that land exactly on probe and output times (taken from integer counters,
//! never summed), probes, particle outputs, the summary with errors against the references, and plots
//! (the outputs and comparisons every solid shares, `solid_core::record`).
//!
//! Output folder: `case.toml` (defaults filled in), `solid/*.vtu` + `solid.pvd`, `probes.csv` (`t`
//! first), `summary.json`, `<probe>.png` for every probe with a reference, and with
//! `checkpoint_interval` `checkpoints/solid_<step>.ckpt` ([`crate::checkpoint`]; [`restart`] continues
//! from one).

use std::path::{Path, PathBuf};
use std::time::Instant;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{anyhow, Context};
use serde::Serialize;
use solid_core::checkpoint::{check_standalone, Hashes, LoopState};
use solid_core::material::Material;
use solid_core::record::{write_summary_json, AnalyticMap, ErrorMap, ProbeInfo, Recorder};
use spillway_infra::io::progress::Progress;
use spillway_infra::io::vtu::{write_vtu, Field};

use crate::checkpoint as ckpt;
use crate::setup::{sample, Setup};
use crate::solver::{von_mises, RotationStats, Solid};

/// The solver's name in outputs.
pub const SOLVER: &str = "solid-solver";

/// Writes one particle output of `solid` to `path`: displacement, velocity, von Mises stress, the stress
/// components, the rotation angle (signed about z in 2D; the angle about the rotation's own axis in 3D),
/// the clamped flag and the particle index.
pub fn write_particles<const D: usize>(path: &Path, solid: &Solid<D>) -> std::io::Result<()> {
    let n = solid.len();
    let f = |v: &nalgebra::Vector3<f64>| [v[0] as f32, v[1] as f32, v[2] as f32];
    let pts: Vec<[f32; 3]> = solid.positions().iter().map(f).collect();
    let disp: Vec<[f32; 3]> = solid
        .positions()
        .iter()
        .zip(solid.reference_positions())
        .map(|(x, x0)| f(&(x - x0)))
        .collect();
    let vel: Vec<[f32; 3]> = solid.velocities().iter().map(f).collect();
    let c = solid.corotated();
    let vm: Vec<f32> = c.iter().map(|c| von_mises(&c.stress) as f32).collect();
    let comp =
        |a: usize, b: usize| -> Vec<f32> { c.iter().map(|c| c.stress[(a, b)] as f32).collect() };
    let angle: Vec<f32> = c
        .iter()
        .map(|c| {
            if D == 2 {
                (2.0 * c.q.k.atan2(c.q.w)) as f32
            } else {
                c.q.angle() as f32
            }
        })
        .collect();
    let clamped: Vec<u32> = solid.clamped().iter().map(|c| *c as u32).collect();
    let id: Vec<u32> = (0..n as u32).collect();
    let (sxx, syy, szz, sxy, syz, sxz) = (
        comp(0, 0),
        comp(1, 1),
        comp(2, 2),
        comp(0, 1),
        comp(1, 2),
        comp(0, 2),
    );
    let mut fields = vec![
        Field::Vector("displacement", &disp),
        Field::Vector("velocity", &vel),
        Field::Scalar("von_mises", &vm),
        Field::Scalar("stress_xx", &sxx),
        Field::Scalar("stress_yy", &syy),
        Field::Scalar("stress_zz", &szz),
        Field::Scalar("stress_xy", &sxy),
    ];
    if D == 3 {
        fields.push(Field::Scalar("stress_yz", &syz));
        fields.push(Field::Scalar("stress_xz", &sxz));
    }
    fields.push(Field::Scalar("rotation_angle", &angle));
    fields.push(Field::UInt("clamped", &clamped));
    fields.push(Field::UInt("id", &id));
    write_vtu(path, &pts, &fields)
}

/// `summary.json`.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// Case name.
    pub case: String,
    /// `"completed"` or the reason the run stopped.
    pub status: String,
    /// Solver and version.
    pub solver: String,
    /// Backend.
    pub backend: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Spacing, m.
    pub dx: f64,
    /// Smoothing length, m.
    pub h: f64,
    /// The material, every modulus resolved.
    pub material: Material,
    /// `c_s = sqrt((K + 4G/3)/rho)`, m/s.
    pub sound_speed: f64,
    /// Particle mass, kg.
    pub particle_mass: f64,
    /// All particles.
    pub particles: usize,
    /// Clamped particles.
    pub clamped_particles: usize,
    /// Reference neighbour pairs (each counted from both sides).
    pub neighbour_pairs: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached, s.
    pub simulated_time: f64,
    /// Wall-clock time of the loop (outputs included), s.
    pub wall_time_s: f64,
    /// Wall-clock time in steps only, s.
    pub step_time_s: f64,
    /// `particles * steps / step_time_s`.
    pub particle_steps_per_second: f64,
    /// Smallest and largest step, s.
    pub dt_range: [f64; 2],
    /// Rotation-extraction iterations.
    pub rotation: RotationStats,
    /// Comparison of each probe with its analytic reference.
    pub analytic: AnalyticMap,
    /// Errors of each probe against its references (analytic series included), at their points.
    pub probe_errors: ErrorMap,
    /// A participant's coupling record (interface timings, windows); absent in standalone runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupling: Option<serde_json::Value>,
}

/// The output folder `results/<name>` unless `out` is given.
pub fn out_dir<const D: usize>(out: &Option<PathBuf>, s: &Setup<D>) -> PathBuf {
    s.base.out_dir(out)
}

/// The identity of the SPH solid's checkpoints for `setup`: the case's physics and its reference
/// particles.
pub fn hashes<const D: usize>(setup: &Setup<D>) -> Hashes {
    solid_core::checkpoint::hashes(
        ckpt::PARTICIPANT,
        solid_core::checkpoint::case_hash(&setup.case, None),
        solid_core::checkpoint::geometry_hash(&setup.x0, &setup.clamped),
    )
}

/// Runs a checked case to its end time, writing into `out`. A run that fails mid-way still writes its
/// summary, with the reason as status, and returns the error.
pub fn run<const D: usize>(setup: &Setup<D>, source: &Path, out: &Path) -> anyhow::Result<Summary> {
    run_with(setup, source, out, None)
}

/// Continues a checked case from the checkpoint at `checkpoint` (already resolved), appending to the
/// outputs in `out`. Refused, touching no output, when the checkpoint is unreadable, corrupt, of another
/// format version or participant, of a case with other physics or other particles, or not before the
/// end time.
pub fn restart<const D: usize>(
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    checkpoint: &Path,
) -> anyhow::Result<Summary> {
    let hashes = hashes(setup);
    let r = ckpt::read(checkpoint, &hashes.id(), D, setup.x0.len())?;
    check_standalone(&r.state, r.window, checkpoint, setup.case.end_time)?;
    let solid = Solid::restore(
        setup.params.clone(),
        setup.x0.clone(),
        setup.clamped.clone(),
        r.solid,
    )
    .map_err(|e| anyhow!("checkpoint {} is corrupt: {e}", checkpoint.display()))?;
    tracing::info!(
        "restarting from {} at t = {} s, step {}",
        checkpoint.display(),
        r.state.t,
        r.state.steps
    );
    run_with(setup, source, out, Some((solid, r.state, r.u_max)))
}

/// Runs from the initial state of `setup`, or from the restored solid, loop state and `u_max` of
/// `resume`, to the case's end time. Checkpoints every `checkpoint_interval`; SIGINT / SIGTERM end the
/// run cleanly at the next step: a last output, a checkpoint, the summary (status "interrupted ...") and
/// an error.
fn run_with<const D: usize>(
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    resume: Option<(Solid<D>, LoopState, f64)>,
) -> anyhow::Result<Summary> {
    let case = &setup.case;
    let t_build = Instant::now();
    let (mut rec, mut solid, mut u_max) = match resume {
        None => {
            let rec = Recorder::open(&setup.base, &None, SOLVER, source, out)?;
            let solid = setup.solid();
            let u_max = solid.u_max();
            (rec, solid, u_max)
        }
        Some((solid, ls, u_max)) => (
            Recorder::resume(&setup.base, &None, SOLVER, source, out, ls)?,
            solid,
            u_max,
        ),
    };
    let p = solid.params().clone();
    tracing::info!(
        "{}: {} particles ({} clamped), {} pairs, dx = {} m, h = {:.4e} m, c_s = {:.3} m/s, built in {:.2} s",
        case.name,
        solid.len(),
        solid.clamped_count(),
        solid.neighbour_pairs(),
        p.dx,
        p.h(),
        p.material.sound_speed(),
        t_build.elapsed().as_secs_f64()
    );

    let hashes = hashes(setup);
    let end = case.end_time;
    let out_every = case.output_interval;
    let probe_every = case.probe_interval.unwrap_or(out_every);
    let ckpt_every = case.checkpoint_interval;
    let mut progress = Progress::new(end);
    let tol = 1e-9
        * probe_every
            .min(out_every)
            .min(ckpt_every.unwrap_or(f64::INFINITY));
    let save = |solid: &Solid<D>, ls: &LoopState, u_max: f64| -> anyhow::Result<()> {
        let t0 = Instant::now();
        let path = ckpt::write(out, &hashes.id(), None, ls, u_max, D, &solid.state())?;
        tracing::info!(
            "checkpoint {} at t = {} s ({:.3} s)",
            path.display(),
            ls.t,
            t0.elapsed().as_secs_f64()
        );
        Ok(())
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handler")?;
    }
    let values =
        |solid: &Solid<D>| -> Vec<f64> { setup.probes.iter().map(|p| sample(p, solid)).collect() };

    let result: anyhow::Result<()> = (|| {
        loop {
            if stop.load(Ordering::Relaxed) {
                // off the output schedule: k_out (the schedule) stays, the file count goes on
                let t = rec.ls.t;
                rec.output(out, t, |path| write_particles(path, &solid))?;
                save(&solid, &rec.ls, u_max)?;
                anyhow::bail!(
                    "interrupted by a signal at step {}, t = {:.6} s; outputs up to here are intact",
                    rec.ls.steps,
                    t
                );
            }
            let t = rec.ls.t;
            if t + tol >= rec.ls.k_probe as f64 * probe_every {
                rec.sample(t, &values(&solid))?;
            }
            if t + tol >= rec.ls.k_out as f64 * out_every {
                // an interrupted run may have written this very state already
                rec.output(out, t, |path| write_particles(path, &solid))?;
                rec.ls.k_out += 1;
            }
            if let Some(every) = ckpt_every {
                if t + tol >= (rec.ls.k_ckpt + 1) as f64 * every {
                    rec.ls.k_ckpt += 1;
                    save(&solid, &rec.ls, u_max)?;
                }
            }
            if t + tol >= end {
                break;
            }
            let ls = &rec.ls;
            let next_event = (ls.k_probe as f64 * probe_every)
                .min(ls.k_out as f64 * out_every)
                .min(
                    ckpt_every
                        .map(|e| (ls.k_ckpt + 1) as f64 * e)
                        .unwrap_or(f64::INFINITY),
                )
                .min(end);
            let dt = p.stable_dt(u_max).min(next_event - t);
            let t0 = Instant::now();
            u_max = solid.step(dt).u_max;
            rec.stepped(dt, t0.elapsed().as_secs_f64());
            rec.ls.t = if (next_event - t - dt).abs() <= tol {
                next_event
            } else {
                t + dt
            };
            if !u_max.is_finite() {
                anyhow::bail!(
                    "the solid state became non-finite at step {}, t = {:.6} s; outputs up to the last one are intact",
                    rec.ls.steps,
                    rec.ls.t
                );
            }
            progress.update(rec.ls.t, rec.ls.steps);
        }
        Ok(())
    })();
    progress.finish();
    let status = match &result {
        Ok(()) => "completed".into(),
        Err(e) if stop.load(Ordering::Relaxed) => format!("interrupted: {e}"),
        Err(e) => format!("failed: {e}"),
    };
    let summary = write_summary(setup, &solid, out, &rec, status, None);
    spillway_infra::cli::run_outcome(result, summary)
}

/// Compares the probes with their references, plots them and writes `summary.json` (standalone and
/// participant runs alike; `coupling` holds a participant's interface record).
pub(crate) fn write_summary<const D: usize>(
    setup: &Setup<D>,
    solid: &Solid<D>,
    out: &Path,
    rec: &Recorder,
    status: String,
    coupling: Option<serde_json::Value>,
) -> anyhow::Result<Summary> {
    let case = &setup.case;
    let p = solid.params();
    let (steps, t, step_time) = (rec.ls.steps, rec.ls.t, rec.step_time);
    let wall = rec.start.elapsed().as_secs_f64();
    let backend = format!("cpu (rayon, {} threads)", rayon::current_num_threads());
    let probes = setup.probes.iter().map(ProbeInfo::from);
    let (analytic, probe_errors) = rec.compare(&setup.base, probes, out);
    let summary = Summary {
        case: case.name.clone(),
        status,
        solver: format!("{SOLVER} {}", env!("CARGO_PKG_VERSION")),
        backend,
        dimension: D,
        dx: p.dx,
        h: p.h(),
        material: p.material,
        sound_speed: p.material.sound_speed(),
        particle_mass: solid.mass(),
        particles: solid.len(),
        clamped_particles: solid.clamped_count(),
        neighbour_pairs: solid.neighbour_pairs(),
        steps,
        simulated_time: t,
        wall_time_s: wall,
        step_time_s: step_time,
        particle_steps_per_second: solid.len() as f64 * steps as f64 / step_time.max(1e-12),
        dt_range: rec.ls.dt_range,
        rotation: solid.rotation_stats(),
        analytic,
        probe_errors,
        coupling,
    };
    write_summary_json(out, &summary)?;
    tracing::info!(
        "{}: {} steps to t = {:.4} s in {:.1} s ({:.3e} particle-steps/s), {} outputs in {}",
        case.name,
        steps,
        t,
        wall,
        summary.particle_steps_per_second,
        rec.pvd.len(),
        out.display()
    );
    Ok(summary)
}
