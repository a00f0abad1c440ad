//! The solid as a participant of a coupled run (`solid-solver participant`): the standalone physics,
//! with the fluid's force on the interface particles added to their elastic force.
//!
//! Per window `n` (data tags as in `docs/interface.md`; the same for every explicit scheme): read the
//! fluid's forces tagged `n`, take `k` equal sub-steps of `dt_w / k` (`k` from the plan, raised for a
//! window where the solid's own stable step is shorter), send the interface particles' positions,
//! velocities and accelerations at `t_{n+1}` tagged `n + 1`. The initial state goes out as tag 0.
//!
//! Implicit schemes: the same per iteration; the coupler accepts the window or has it stepped again
//! from a clone of the solid taken at its start ([`coupler::Participant::iterate_window`]).

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use coupler::{Command, Hello, Participant, Role, WindowState};

use crate::checkpoint::{self as ckpt, LoopState};
use crate::interface::{apply_forces, pack_state, surface_particles};
use crate::run::{open_outputs, resume_outputs, write_particles, write_summary, Record, Summary};
use crate::setup::Setup;
use crate::solver::Solid;

/// How long to wait for the coupler's plan after the hello.
const OPEN_TIMEOUT: Duration = Duration::from_secs(120);

/// Runs the solid side of coupled run `run_id`, writing into `out`.
pub fn run_participant<const D: usize>(
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    run_id: &str,
    restart: Option<&Path>,
) -> anyhow::Result<Summary> {
    let solid = setup.solid();
    let p = solid.params().clone();
    let radius = 2.0 * 2.0 * p.h();
    let ids = surface_particles(solid.reference_positions(), D, p.dx, radius);
    let hello = Hello {
        role: Role::Solid,
        dimension: D as u32,
        interface_count: ids.len() as u32,
        ids_hash: coupler::ids_hash(ids.iter().copied()),
        stable_dt: p.stable_dt(0.0),
        pid: std::process::id(),
    };
    Participant::take_part(run_id, hello, OPEN_TIMEOUT, |iface, plan| {
        drive(setup, solid, &ids, source, out, iface, plan, restart)
    })
}

fn drive<const D: usize>(
    setup: &Setup<D>,
    mut solid: Solid<D>,
    ids: &[u32],
    source: &Path,
    out: &Path,
    iface: &mut Participant,
    plan: &coupler::Plan,
    restart: Option<&Path>,
) -> anyhow::Result<Summary> {
    let case = &setup.case;
    let p = solid.params().clone();
    let dt_w = plan.time_window;
    let first = plan.first_window;
    let hash = ckpt::case_hash(case);
    let reference = ckpt::reference_hash(&setup.x0, &setup.clamped);
    // A restart reads its checkpoint before touching any output.
    let restored = match (first, restart) {
        (0, None) => None,
        (0, Some(c)) => bail!(
            "--restart {} given, but the coupler's plan starts at window 0",
            c.display()
        ),
        (w, None) => bail!(
            "the coupler's plan continues from window {w}, but no --restart checkpoint was given"
        ),
        (w, Some(c)) => {
            let r = ckpt::read(c, &hash, &reference, D, setup.x0.len())?;
            if r.window != Some(w) {
                bail!(
                    "checkpoint {} is of window {:?}; the coupler's plan continues from window {w}",
                    c.display(),
                    r.window
                );
            }
            let restored = Solid::restore(
                setup.params.clone(),
                setup.x0.clone(),
                setup.clamped.clone(),
                r.solid,
            )
            .map_err(|e| anyhow!("checkpoint {} is corrupt: {e}", c.display()))?;
            Some((restored, r.state))
        }
    };
    let (mut csv, mut pvd, history_t, history, ls) = match restored {
        None => {
            let (csv, pvd) = open_outputs(setup, "solid-solver", source, out)?;
            (
                csv,
                pvd,
                Vec::new(),
                vec![Vec::new(); setup.probes.len()],
                None,
            )
        }
        Some((restored, ls)) => {
            solid = restored;
            let (csv, pvd, t, v) = resume_outputs(setup, "solid-solver", source, out, ls.t)?;
            tracing::info!(
                "{}: solid participant restarted from window {first} (t = {} s)",
                case.name,
                ls.t
            );
            (csv, pvd, t, v, Some(ls))
        }
    };
    tracing::info!(
        "{}: solid participant, {} particles ({} clamped, {} on the interface), window {:.4e} s = {} sub-steps of the solid's {:.4e} s",
        case.name,
        solid.len(),
        solid.clamped_count(),
        ids.len(),
        dt_w,
        plan.substeps,
        p.stable_dt(0.0)
    );
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handler")?;
    }
    let mut rec = Record {
        history_t,
        history,
        steps: ls.as_ref().map_or(0, |l| l.steps),
        t: ls.as_ref().map_or(0.0, |l| l.t),
        dt_range: ls.as_ref().map_or([f64::INFINITY, 0.0], |l| l.dt_range),
        start: Instant::now(),
        step_time: 0.0,
        outputs: pvd.len(),
    };
    let mut packed = Vec::new();
    let mut forces = Vec::new();
    let mut u_max = ls
        .as_ref()
        .map_or_else(|| solid.u_max(), |l| f64::from_bits(l.u_max_bits));
    let mut last_output = ls.as_ref().and_then(|l| l.last_output);
    let result: anyhow::Result<()> = (|| {
        // Each interface particle's own volume (the fluid needs no assumption about this lattice).
        iface.write_volumes(&vec![solid.volume() as f32; ids.len()])?;
        pack_state(&solid, ids, &mut packed);
        iface.write(first, &packed)?;
        let mut sample = |solid: &Solid<D>, rec: &mut Record, t: f64| -> anyhow::Result<()> {
            let values: Vec<f64> = setup.probes.iter().map(|p| p.sample(solid)).collect();
            csv.row(t, &values)?;
            rec.history_t.push(t);
            for (h, v) in rec.history.iter_mut().zip(&values) {
                h.push(*v);
            }
            Ok(())
        };
        if first == 0 {
            sample(&solid, &mut rec, 0.0)?;
            output(&solid, out, &mut pvd, &mut rec, &mut last_output, 0.0)?;
        }
        for n in first..plan.windows {
            loop {
                match iface.begin_window(n)? {
                    Command::Go => break,
                    Command::Stop { reason } => {
                        bail!("stopped by the coupler before window {n}: {reason}")
                    }
                    Command::Save { window } => {
                        let saved = Saved {
                            out,
                            hash: &hash,
                            reference: &reference,
                            every: plan.checkpoint_every,
                        };
                        saved.write::<D>(&solid, &rec, u_max, last_output, window)?;
                        iface.saved(window)?;
                    }
                }
            }
            let mut win = Window {
                solid: &mut solid,
                steps: &mut rec.steps,
                u_max: &mut u_max,
            };
            let mut window_s = 0.0;
            let mut dt_range = rec.dt_range;
            iface.iterate_window(n, &mut win, |iface, w, _k| -> anyhow::Result<()> {
                iface.read(n, &mut forces)?;
                if forces.len() != 3 * ids.len() {
                    bail!(
                        "the fluid sent {} floats for {} interface particles (expected {})",
                        forces.len(),
                        ids.len(),
                        3 * ids.len()
                    );
                }
                apply_forces(w.solid, ids, &forces);
                let own = (dt_w / p.stable_dt(*w.u_max) * (1.0 - 1e-9)).ceil() as u32;
                let k = plan.substeps.max(own).max(1);
                let dt = dt_w / k as f64;
                let t0 = Instant::now();
                for _ in 0..k {
                    *w.u_max = w.solid.step(dt).u_max;
                    *w.steps += 1;
                }
                window_s += t0.elapsed().as_secs_f64();
                dt_range = [dt_range[0].min(dt), dt_range[1].max(dt)];
                if !w.u_max.is_finite() {
                    bail!(
                        "the solid state became non-finite in window {n}, t = {:.6} s",
                        (n + 1) as f64 * dt_w
                    );
                }
                pack_state(w.solid, ids, &mut packed);
                iface.write(n + 1, &packed)?;
                Ok(())
            })?;
            rec.step_time += window_s;
            rec.dt_range = dt_range;
            let done = n + 1;
            rec.t = done as f64 * dt_w;
            if done % plan.probe_every == 0 {
                let t = rec.t;
                sample(&solid, &mut rec, t)?;
            }
            if done % plan.output_every == 0 || done == plan.windows {
                let t = rec.t;
                output(&solid, out, &mut pvd, &mut rec, &mut last_output, t)?;
            }
            if plan.checkpoint_every > 0 && done % plan.checkpoint_every == 0 {
                let saved = Saved {
                    out,
                    hash: &hash,
                    reference: &reference,
                    every: plan.checkpoint_every,
                };
                saved.write::<D>(&solid, &rec, u_max, last_output, done)?;
            }
            iface.end_window(n, p.stable_dt(u_max))?;
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                bail!(
                    "interrupted by a signal after window {n}, t = {:.6} s",
                    rec.t
                );
            }
        }
        Ok(())
    })();
    if result.is_err() {
        let t = rec.t;
        let _ = output(&solid, out, &mut pvd, &mut rec, &mut last_output, t);
    }
    let status = match &result {
        Ok(()) => "completed".to_string(),
        Err(e) if stop.load(std::sync::atomic::Ordering::Relaxed) => format!("interrupted: {e:#}"),
        Err(e) => format!("failed: {e:#}"),
    };
    let t = iface.timings();
    let coupling = serde_json::json!({
        "role": "solid",
        "scheme": plan.scheme,
        "time_window": dt_w,
        "substeps": plan.substeps,
        "windows": t.windows,
        "iterations": iface.iterations(),
        "interface_particles": ids.len(),
        "compute_s": rec.step_time,
        "wait_s": t.wait_s,
        "exchange_s": t.exchange_s,
    });
    let summary = write_summary(setup, &solid, out, &rec, status, Some(coupling));
    sph_core::cli::run_outcome(result, summary)
}

/// What a window changes, for an implicit scheme's in-memory snapshot: the particles (the whole
/// solid, cloned), the step counter and the speed that sets the next sub-step.
struct Window<'a, const D: usize> {
    solid: &'a mut Solid<D>,
    steps: &'a mut u64,
    u_max: &'a mut f64,
}

impl<const D: usize> WindowState for Window<'_, D> {
    type Snapshot = (Solid<D>, u64, f64);

    fn save_window(&self) -> Self::Snapshot {
        (self.solid.clone(), *self.steps, *self.u_max)
    }

    fn restore_window(&mut self, s: &Self::Snapshot) {
        self.solid.clone_from(&s.0);
        *self.steps = s.1;
        *self.u_max = s.2;
    }
}

/// Where and how a coupled solid checkpoint is written.
struct Saved<'a> {
    out: &'a Path,
    hash: &'a str,
    reference: &'a str,
    every: u64,
}

impl Saved<'_> {
    /// The checkpoint of window boundary `window` (`solid_w<window>.ckpt`).
    fn write<const D: usize>(
        &self,
        solid: &Solid<D>,
        rec: &Record,
        u_max: f64,
        last_output: Option<f64>,
        window: u64,
    ) -> anyhow::Result<()> {
        let ls = LoopState {
            t: rec.t,
            steps: rec.steps,
            k_out: rec.outputs as u64,
            k_probe: rec.history_t.len() as u64,
            k_ckpt: window.checked_div(self.every).unwrap_or(0),
            dt_range: rec.dt_range,
            u_max_bits: u_max.to_bits(),
            last_output,
        };
        ckpt::write_named(
            self.out,
            &format!("{}_w{window:010}.ckpt", ckpt::PREFIX),
            Some(window),
            self.hash,
            self.reference,
            D,
            &solid.state(),
            &ls,
        )?;
        Ok(())
    }
}

/// A particle output at `t`, unless one was written there already.
fn output<const D: usize>(
    solid: &Solid<D>,
    out: &Path,
    pvd: &mut sph_core::io::pvd::PvdSeries,
    rec: &mut Record,
    last: &mut Option<f64>,
    t: f64,
) -> anyhow::Result<()> {
    if *last == Some(t) {
        return Ok(());
    }
    let name = format!("solid_{:05}.vtu", rec.outputs);
    write_particles(&out.join("solid").join(&name), solid)?;
    pvd.push(t, &format!("solid/{name}"))?;
    rec.outputs += 1;
    *last = Some(t);
    Ok(())
}
