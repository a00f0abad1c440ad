//! The solid side of a coupled run, once for every solid solver (`docs/interface.md`): a solver
//! implements [`CoupledSolid`] (its interface points, packing, forces, one window's steps, snapshots,
//! checkpoints, outputs, summary) and [`run_participant`] does the rest.
//!
//! After the coupler's plan: each interface point's volume, then the state at `t_0` tagged 0 (or at the
//! restart's window). Window `n`: read the fluid's forces tagged `n`, apply them, step the window, send
//! the interface points' positions, velocities and accelerations at `t_{n+1}` tagged `n + 1`; probes,
//! outputs and checkpoints (`solid_w<window>.ckpt`, at the coupler's `Save` and every
//! `checkpoint_every` windows) on the plan's schedule. Implicit schemes: every iteration of a window
//! starts from an in-memory snapshot of its start ([`coupler::Participant::iterate_window`]). However
//! the run ends, the outputs written stay readable and the summary says how it ended.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use coupler::{Hello, Participant, Plan, Role, WindowState};

use crate::checkpoint::LoopState;
use crate::record::Recorder;

/// How long to wait for the coupler's plan after the hello.
const OPEN_TIMEOUT: Duration = Duration::from_secs(120);

/// How a participant's run ended, for its summary.
pub struct Ended {
    /// `"completed"`, or `"failed: ..."` / `"interrupted: ..."`.
    pub status: String,
    /// The coupling record (`summary.json`'s `coupling`).
    pub coupling: serde_json::Value,
}

/// What a solid solver provides to take part in a coupled run.
pub trait CoupledSolid {
    /// What an implicit scheme's snapshot of a window's start holds (the step counter is kept apart).
    type Snapshot;

    /// The solver's name (`solid-solver`, `fem-solid`).
    fn solver(&self) -> &'static str;
    /// The case's name, for logs.
    fn case_name(&self) -> &str;
    /// The case's dimension.
    fn dimension(&self) -> usize;
    /// Stable ids of the interface points, ascending (their order on the wire).
    fn interface_ids(&self) -> Vec<u32>;
    /// Each interface point's volume, m^3 (m^2 in 2D).
    fn volumes(&self) -> Vec<f32>;
    /// Positions, velocities and accelerations of the interface points, 9 floats each.
    fn pack_state(&self, out: &mut Vec<f32>);
    /// The fluid's force on each interface point (3 floats each, the length checked).
    fn apply_forces(&mut self, forces: &[f32]);
    /// Steps window `n` of length `dt_w` in at least `substeps` steps; returns the steps taken and
    /// their length. A non-finite state is an error naming the window.
    fn step_window(&mut self, n: u64, dt_w: f64, substeps: u32) -> anyhow::Result<(u64, f64)>;
    /// The longest stable window the solid allows now, s (an implicit solid: the run's end time).
    fn stable_dt(&self) -> f64;
    /// A snapshot of the window's start.
    fn save(&self) -> Self::Snapshot;
    /// Back to `s`.
    fn restore(&mut self, s: &Self::Snapshot);
    /// The probes' values now.
    fn probe_values(&self) -> Vec<f64>;
    /// Writes an output of the current state to `path` (`.vtu`).
    fn write_output(&self, path: &Path) -> std::io::Result<()>;
    /// Opens the outputs in `out` (`Recorder::open` with the solver's section).
    fn open_outputs(&self, source: &Path, out: &Path) -> anyhow::Result<Recorder>;
    /// Continues the outputs in `out` at the checkpoint's loop state.
    fn resume_outputs(&self, source: &Path, out: &Path, ls: LoopState) -> anyhow::Result<Recorder>;
    /// Writes the checkpoint of window boundary `window` with loop state `ls` into `out`.
    fn write_checkpoint(&self, out: &Path, window: u64, ls: &LoopState) -> anyhow::Result<()>;
    /// Restores the checkpoint at `path`; returns its loop state and window.
    fn read_checkpoint(&mut self, path: &Path) -> anyhow::Result<(LoopState, Option<u64>)>;
    /// Logs what the participant runs with the plan.
    fn log_start(&self, plan: &Plan, interface: usize);
    /// The solver's own entries of the coupling record (`summary.json`'s `coupling`).
    fn coupling_extra(&self) -> serde_json::Map<String, serde_json::Value> {
        serde_json::Map::new()
    }
    /// Compares, plots and writes `summary.json` with how the run `ended`.
    fn write_summary(&self, out: &Path, rec: &Recorder, ended: Ended) -> anyhow::Result<()>;
}

/// Runs `solid` as the solid side of coupled run `run_id`, writing into `out`; with `restart`, from that
/// checkpoint at the window the coupler's plan continues from.
pub fn run_participant<S: CoupledSolid>(
    mut solid: S,
    source: &Path,
    out: &Path,
    run_id: &str,
    restart: Option<&Path>,
) -> anyhow::Result<()> {
    let ids = solid.interface_ids();
    let hello = Hello {
        role: Role::Solid,
        dimension: solid.dimension() as u32,
        interface_count: ids.len() as u32,
        ids_hash: coupler::ids_hash(ids.iter().copied()),
        stable_dt: solid.stable_dt(),
        pid: std::process::id(),
    };
    Participant::take_part(run_id, hello, OPEN_TIMEOUT, |iface, plan| {
        drive(&mut solid, ids.len(), source, out, iface, plan, restart)
    })
}

/// What a window changes, for an implicit scheme's in-memory snapshot: the solver's state and the step
/// counter.
struct Window<'a, S> {
    solid: &'a mut S,
    steps: &'a mut u64,
}

impl<S: CoupledSolid> WindowState for Window<'_, S> {
    type Snapshot = (S::Snapshot, u64);

    fn save_window(&mut self) -> Self::Snapshot {
        (self.solid.save(), *self.steps)
    }

    fn restore_window(&mut self, s: &Self::Snapshot) {
        self.solid.restore(&s.0);
        *self.steps = s.1;
    }
}

fn drive<S: CoupledSolid>(
    solid: &mut S,
    interface: usize,
    source: &Path,
    out: &Path,
    iface: &mut Participant,
    plan: &Plan,
    restart: Option<&Path>,
) -> anyhow::Result<()> {
    let dt_w = plan.time_window;
    let first = plan.first_window;
    // A restart reads its checkpoint before touching any output.
    let restored = match coupler::restart_point(first, restart)? {
        None => None,
        Some((c, w)) => {
            let (ls, window) = solid.read_checkpoint(c)?;
            coupler::check_restart_window(c, window, w)?;
            Some(ls)
        }
    };
    let mut rec = match restored {
        None => solid.open_outputs(source, out)?,
        Some(ls) => {
            tracing::info!(
                "{}: {} participant restarted from window {first} (t = {} s)",
                solid.case_name(),
                solid.solver(),
                ls.t
            );
            solid.resume_outputs(source, out, ls)?
        }
    };
    solid.log_start(plan, interface);
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handler")?;
    }
    let save = |solid: &S, rec: &Recorder, window: u64| -> anyhow::Result<()> {
        // the probe counter is the recorder's own; outputs and checkpoints follow the windows
        let ls = LoopState {
            k_out: rec.pvd.len() as u64,
            k_ckpt: window.checked_div(plan.checkpoint_every).unwrap_or(0),
            ..rec.ls.clone()
        };
        solid.write_checkpoint(out, window, &ls)
    };
    let mut packed = Vec::new();
    let mut forces = Vec::new();
    let result: anyhow::Result<()> = (|| {
        iface.write_volumes(&solid.volumes())?;
        solid.pack_state(&mut packed);
        iface.write(first, &packed)?;
        if first == 0 {
            rec.sample(0.0, &solid.probe_values())?;
            rec.output(out, 0.0, |p| solid.write_output(p))?;
        }
        for n in first..plan.windows {
            iface.begin_window_saving(n, |window| save(solid, &rec, window))?;
            let mut win = Window {
                solid: &mut *solid,
                steps: &mut rec.ls.steps,
            };
            let mut window_s = 0.0;
            let mut dt_range = rec.ls.dt_range;
            iface.iterate_window(n, &mut win, |iface, w, _k| -> anyhow::Result<()> {
                iface.read(n, &mut forces)?;
                if forces.len() != 3 * interface {
                    bail!(
                        "the fluid sent {} floats for {} interface particles (expected {})",
                        forces.len(),
                        interface,
                        3 * interface
                    );
                }
                w.solid.apply_forces(&forces);
                let t0 = Instant::now();
                let (steps, dt) = w.solid.step_window(n, dt_w, plan.substeps)?;
                *w.steps += steps;
                window_s += t0.elapsed().as_secs_f64();
                dt_range = [dt_range[0].min(dt), dt_range[1].max(dt)];
                w.solid.pack_state(&mut packed);
                iface.write(n + 1, &packed)?;
                Ok(())
            })?;
            rec.step_time += window_s;
            rec.ls.dt_range = dt_range;
            let done = n + 1;
            rec.ls.t = done as f64 * dt_w;
            let t = rec.ls.t;
            if done % plan.probe_every == 0 {
                rec.sample(t, &solid.probe_values())?;
            }
            if done % plan.output_every == 0 || done == plan.windows {
                rec.output(out, t, |p| solid.write_output(p))?;
            }
            if plan.checkpoint_every > 0 && done % plan.checkpoint_every == 0 {
                save(solid, &rec, done)?;
            }
            iface.end_window(n, solid.stable_dt())?;
            if stop.load(Ordering::Relaxed) {
                bail!("interrupted by a signal after window {n}, t = {t:.6} s");
            }
        }
        Ok(())
    })();
    if result.is_err() {
        let t = rec.ls.t;
        let _ = rec.output(out, t, |p| solid.write_output(p));
    }
    let status = match &result {
        Ok(()) => "completed".to_string(),
        Err(e) if stop.load(Ordering::Relaxed) => format!("interrupted: {e:#}"),
        Err(e) => format!("failed: {e:#}"),
    };
    let t = iface.timings();
    let mut coupling = serde_json::json!({
        "role": "solid",
        "solver": solid.solver(),
        "scheme": plan.scheme,
        "time_window": dt_w,
        "substeps": plan.substeps.max(1),
        "windows": t.windows,
        "iterations": iface.iterations(),
        "interface_particles": interface,
        "compute_s": rec.step_time,
        "wait_s": t.wait_s,
        "exchange_s": t.exchange_s,
    });
    if let Some(map) = coupling.as_object_mut() {
        map.extend(solid.coupling_extra());
    }
    let summary = solid.write_summary(out, &rec, Ended { status, coupling });
    spillway_infra::cli::run_outcome(result, summary)
}
