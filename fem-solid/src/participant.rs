//! The finite-element solid as the solid participant of a coupled run (`fem-solid participant`), the
//! same contract as the SPH solid's (`docs/interface.md`): after the plan it sends each interface point's
//! volume, then its state at `t_0` tagged 0; window `n`: read the fluid's forces on the points tagged
//! `n`, spread them to the nodes, take the plan's sub-steps (one implicit step by default: the solid
//! reports no stability limit below the run's end time) and send the points' positions, velocities and
//! accelerations at `t_{n+1}` tagged `n + 1`. Checkpoints `solid_w<window>.ckpt` at the coupler's
//! `Save` and every `checkpoint_every` windows; a restart continues from one bit-identically. Implicit
//! schemes: every iteration of a window starts from an in-memory snapshot of the window's start
//! ([`coupler::Participant::iterate_window`]).

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use coupler::{Command, Hello, Participant, Role, WindowState};

use crate::checkpoint as ckpt;
use crate::run::{build_solid, case_hash, log_setup, Recorder};
use crate::setup::FemSetup;
use crate::solver::FemSolid;

/// How long to wait for the coupler's plan after the hello.
const OPEN_TIMEOUT: Duration = Duration::from_secs(120);

/// Runs the solid side of coupled run `run_id`, writing into `out`.
pub fn run_participant<const D: usize>(
    s: &FemSetup<D>,
    source: &Path,
    out: &Path,
    run_id: &str,
    restart: Option<&Path>,
) -> anyhow::Result<()> {
    let (points, volume) = s.interface_points()?;
    let ids: Vec<u32> = (0..points.len() as u32).collect();
    let hello = Hello {
        role: Role::Solid,
        dimension: D as u32,
        interface_count: points.len() as u32,
        ids_hash: coupler::ids_hash(ids.iter().copied()),
        // implicit: no stability limit; one step per window unless the case sets coupling.substeps
        stable_dt: s.base.case.end_time,
        pid: std::process::id(),
    };
    Participant::take_part(run_id, hello, OPEN_TIMEOUT, |iface, plan| {
        drive(s, &points, volume, source, out, iface, plan, restart)
    })
}

fn drive<const D: usize>(
    s: &FemSetup<D>,
    points: &crate::interface::PointSet,
    volume: f64,
    source: &Path,
    out: &Path,
    iface: &mut Participant,
    plan: &coupler::Plan,
    restart: Option<&Path>,
) -> anyhow::Result<()> {
    let first = plan.first_window;
    let hash = case_hash(s);
    let mut solid = build_solid(s)?;
    // A restart reads its checkpoint before touching any output.
    let resumed = match (first, restart) {
        (0, None) => None,
        (0, Some(c)) => bail!(
            "--restart {} given, but the coupler's plan starts at window 0",
            c.display()
        ),
        (w, None) => bail!(
            "the coupler's plan continues from window {w}, but no --restart checkpoint was given"
        ),
        (w, Some(c)) => {
            let (ls, window) = ckpt::read(c, &hash, &mut solid)?;
            if window != Some(w) {
                bail!(
                    "checkpoint {} is of window {window:?}; the coupler's plan continues from window {w}",
                    c.display()
                );
            }
            Some(ls)
        }
    };
    log_setup(s, &solid);
    let dt_w = plan.time_window;
    let k = plan.substeps.max(1);
    let dt = dt_w / k as f64;
    tracing::info!(
        "{}: finite-element solid participant, {} interface points (spacing {} m), window {:.4e} s = {} implicit step(s)",
        s.base.case.name,
        points.len(),
        s.fem.interface_spacing.unwrap(),
        dt_w,
        k
    );
    let mut rec = match &resumed {
        None => Recorder::open(s, source, out)?,
        Some(ls) => {
            tracing::info!(
                "{}: finite-element solid participant restarted from window {first} (t = {} s)",
                s.base.case.name,
                ls.t
            );
            Recorder::resume(s, source, out, ls)?
        }
    };
    let save = |solid: &FemSolid, rec: &Recorder, window: u64| -> anyhow::Result<()> {
        let name = format!("{}_w{window:010}.ckpt", ckpt::PREFIX);
        ckpt::write(
            out,
            &name,
            Some(window),
            &hash,
            solid,
            &rec.loop_state(solid),
        )?;
        Ok(())
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handler")?;
    }
    let mut packed = Vec::new();
    let mut forces = Vec::new();
    let mut newton_max = 0u32;
    let result: anyhow::Result<()> = (|| {
        iface.write_volumes(&vec![volume as f32; points.len()])?;
        points.pack_state(&solid, &mut packed);
        iface.write(first, &packed)?;
        if first == 0 {
            rec.sample(s, &solid, 0.0)?;
            rec.output(out, &solid, 0.0)?;
        }
        for n in first..plan.windows {
            loop {
                match iface.begin_window(n)? {
                    Command::Go => break,
                    Command::Stop { reason } => {
                        bail!("stopped by the coupler before window {n}: {reason}")
                    }
                    Command::Save { window } => {
                        save(&solid, &rec, window)?;
                        iface.saved(window)?;
                    }
                }
            }
            let mut win = Window {
                solid: &mut solid,
                steps: &mut rec.steps,
            };
            let mut window_s = 0.0;
            iface.iterate_window(n, &mut win, |iface, w, _k| -> anyhow::Result<()> {
                iface.read(n, &mut forces)?;
                if forces.len() != 3 * points.len() {
                    bail!(
                        "the fluid sent {} floats for {} interface points (expected {})",
                        forces.len(),
                        points.len(),
                        3 * points.len()
                    );
                }
                points.spread(w.solid, &forces);
                let t0 = Instant::now();
                for _ in 0..k {
                    let st = w
                        .solid
                        .step(dt)
                        .with_context(|| format!("window {n}, t = {:.6} s", n as f64 * dt_w))?;
                    newton_max = newton_max.max(st.newton_iterations);
                    *w.steps += 1;
                }
                window_s += t0.elapsed().as_secs_f64();
                points.pack_state(w.solid, &mut packed);
                iface.write(n + 1, &packed)?;
                Ok(())
            })?;
            rec.step_time += window_s;
            let done = n + 1;
            rec.t = done as f64 * dt_w;
            if done % plan.probe_every == 0 {
                let t = rec.t;
                rec.sample(s, &solid, t)?;
            }
            if done % plan.output_every == 0 || done == plan.windows {
                let t = rec.t;
                rec.output(out, &solid, t)?;
            }
            if plan.checkpoint_every > 0 && done % plan.checkpoint_every == 0 {
                save(&solid, &rec, done)?;
            }
            iface.end_window(n, s.base.case.end_time)?;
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
        let _ = rec.output(out, &solid, t);
    }
    let status = match &result {
        Ok(()) => "completed".to_string(),
        Err(e) if stop.load(std::sync::atomic::Ordering::Relaxed) => format!("interrupted: {e:#}"),
        Err(e) => format!("failed: {e:#}"),
    };
    let t = iface.timings();
    let coupling = serde_json::json!({
        "role": "solid",
        "solver": "fem-solid",
        "scheme": plan.scheme,
        "time_window": dt_w,
        "substeps": k,
        "windows": t.windows,
        "iterations": iface.iterations(),
        "interface_particles": points.len(),
        "compute_s": rec.step_time,
        "wait_s": t.wait_s,
        "exchange_s": t.exchange_s,
        "newton_max": newton_max,
    });
    let summary = rec.summary(s, &solid, out, dt, status, Some(coupling));
    sph_core::cli::run_outcome(result, summary).map(|_| ())
}

/// What a window changes, for an implicit scheme's in-memory snapshot: the displacements, velocities
/// and accelerations (the nodal point forces are set afresh by every iteration) and the step counter.
/// The factorization modified Newton reuses is left as it is: it only sets how the next solve
/// converges, and a repeated iteration starting from another one converges to the same tolerance.
struct Window<'a> {
    solid: &'a mut FemSolid,
    steps: &'a mut u64,
}

impl WindowState for Window<'_> {
    type Snapshot = (crate::solver::FemState, u64);

    fn save_window(&self) -> Self::Snapshot {
        (self.solid.state().clone(), *self.steps)
    }

    fn restore_window(&mut self, s: &Self::Snapshot) {
        self.solid
            .set_state(s.0.clone())
            .expect("a snapshot of this solid has its lengths");
        *self.steps = s.1;
    }
}
