//! The standalone loop: fixed implicit steps of `solid.fem.time_step` (probe and output times are whole
//! numbers of steps, so they are hit exactly), probes interpolated at their points, mesh outputs, and the
//! summary with the errors against the references (the SPH solid's comparison and plots, shared).
//!
//! Output folder: `case.toml`, `solid/solid_<n>.vtu` + `solid.pvd` (the mesh: cells with stress),
//! `probes.csv`, `summary.json`, `<probe>.png`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use serde::Serialize;
use solid_solver::case::{FemLaw, SolidProbeKind};
use solid_solver::material::Material;
use solid_solver::run::{
    compare_probes, open_outputs, resume_outputs, AnalyticMap, ErrorMap, ProbeInfo,
};
use sph_core::io::atomic::write_atomic;
use sph_core::io::probes_csv::ProbeCsv;
use sph_core::io::progress::Progress;
use sph_core::io::pvd::PvdSeries;

use crate::checkpoint::{self as ckpt, LoopState};
use crate::output::write_mesh;
use crate::setup::{FemProbe, FemSetup};
use crate::solver::FemSolid;

/// Newton iterations per step.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct NewtonStats {
    /// Mean per step.
    pub mean: f64,
    /// Most in one step.
    pub max: u32,
}

/// `summary.json`.
#[derive(Debug, Serialize)]
pub struct FemSummary {
    /// Case name.
    pub case: String,
    /// `"completed"` or why the run stopped.
    pub status: String,
    /// Solver and version.
    pub solver: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Element order (1: Q4/hex8, 2: Q9/hex27).
    pub order: u32,
    /// Constitutive law.
    pub law: FemLaw,
    /// Target element size, m.
    pub element_size: f64,
    /// Spacing of the points exchanged with a fluid (`solid.fem.interface_spacing`), m.
    pub dx: f64,
    /// Elements.
    pub elements: usize,
    /// Nodes.
    pub nodes: usize,
    /// Free degrees of freedom.
    pub free_dofs: usize,
    /// Non-zeros of the tangent.
    pub nonzeros: usize,
    /// The material.
    pub material: Material,
    /// Total mass, kg (per metre in 2D).
    pub mass: f64,
    /// Steps taken.
    pub steps: u64,
    /// Step, s.
    pub time_step: f64,
    /// Simulated time reached, s.
    pub simulated_time: f64,
    /// Wall-clock time of the loop, s.
    pub wall_time_s: f64,
    /// Wall-clock time in steps, s.
    pub step_time_s: f64,
    /// Steps per second of step time.
    pub steps_per_second: f64,
    /// Newton iterations per step.
    pub newton: NewtonStats,
    /// LU factorizations of the effective tangent (modified Newton reuses one while it converges fast).
    pub factorizations: u64,
    /// Kinetic energy at the end, J (per metre in 2D).
    pub kinetic_energy: f64,
    /// Analytic comparisons by probe.
    pub analytic: AnalyticMap,
    /// Errors against each reference, by probe.
    pub probe_errors: ErrorMap,
    /// A participant's coupling record.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupling: Option<serde_json::Value>,
}

/// The output folder `results/<name>` unless `out` is given (the SPH solid's rule).
pub fn out_dir<const D: usize>(out: &Option<PathBuf>, s: &FemSetup<D>) -> PathBuf {
    solid_solver::run::out_dir(out, &s.base)
}

/// The solver for a setup.
pub fn build_solid<const D: usize>(s: &FemSetup<D>) -> anyhow::Result<FemSolid> {
    FemSolid::new(s.mesh.clone(), s.params.clone(), s.v0.clone())
}

/// A probe's value now.
pub fn sample(p: &FemProbe, solid: &FemSolid) -> f64 {
    match p.kind {
        SolidProbeKind::Displacement => p.at.displacement(solid, 0)[p.component],
        SolidProbeKind::Velocity => p.at.velocity(solid, 0)[p.component],
    }
}

/// Probe samples, outputs and timings of a loop.
pub struct Recorder {
    /// probes.csv
    pub csv: ProbeCsv,
    /// solid.pvd
    pub pvd: PvdSeries,
    /// Sample times.
    pub history_t: Vec<f64>,
    /// Samples per probe.
    pub history: Vec<Vec<f64>>,
    /// Steps.
    pub steps: u64,
    /// Time reached.
    pub t: f64,
    /// Loop start.
    pub start: Instant,
    /// Time in steps, s.
    pub step_time: f64,
    /// The time of the last mesh output.
    pub last_output: Option<f64>,
}

impl Recorder {
    /// Opens the outputs in `out` (`case.toml`, `probes.csv`, `solid.pvd`).
    pub fn open<const D: usize>(
        s: &FemSetup<D>,
        source: &Path,
        out: &Path,
    ) -> anyhow::Result<Self> {
        let (csv, pvd) = open_outputs(&s.base, "fem-solid", source, out)?;
        Ok(Self {
            csv,
            pvd,
            history_t: Vec::new(),
            history: vec![Vec::new(); s.probes.len()],
            steps: 0,
            t: 0.0,
            start: Instant::now(),
            step_time: 0.0,
            last_output: None,
        })
    }

    /// Continues the outputs of `out` at the checkpoint's time `t` (later rows and files dropped).
    pub fn resume<const D: usize>(
        s: &FemSetup<D>,
        source: &Path,
        out: &Path,
        ls: &LoopState,
    ) -> anyhow::Result<Self> {
        let (csv, pvd, history_t, history) =
            resume_outputs(&s.base, "fem-solid", source, out, ls.t)?;
        Ok(Self {
            csv,
            pvd,
            history_t,
            history,
            steps: ls.steps,
            t: ls.t,
            start: Instant::now(),
            step_time: 0.0,
            last_output: ls.last_output,
        })
    }

    /// The loop state a checkpoint records.
    pub fn loop_state(&self, solid: &FemSolid) -> LoopState {
        LoopState {
            t: self.t,
            steps: self.steps,
            newton_total: solid.newton_total,
            newton_max: solid.newton_max,
            factorizations: solid.factorizations,
            last_output: self.last_output,
        }
    }

    /// One probe row at `t`.
    pub fn sample<const D: usize>(
        &mut self,
        s: &FemSetup<D>,
        solid: &FemSolid,
        t: f64,
    ) -> anyhow::Result<()> {
        let values: Vec<f64> = s.probes.iter().map(|p| sample(p, solid)).collect();
        self.csv.row(t, &values)?;
        self.history_t.push(t);
        for (h, v) in self.history.iter_mut().zip(&values) {
            h.push(*v);
        }
        Ok(())
    }

    /// A mesh output at `t` (once per time).
    pub fn output(&mut self, out: &Path, solid: &FemSolid, t: f64) -> anyhow::Result<()> {
        if self.last_output == Some(t) {
            return Ok(());
        }
        let name = format!("solid_{:05}.vtu", self.pvd.len());
        write_mesh(&out.join("solid").join(&name), solid)
            .with_context(|| format!("writing {name}"))?;
        self.pvd.push(t, &format!("solid/{name}"))?;
        self.last_output = Some(t);
        Ok(())
    }

    /// Compares, plots and writes `summary.json`.
    pub fn summary<const D: usize>(
        &self,
        s: &FemSetup<D>,
        solid: &FemSolid,
        out: &Path,
        time_step: f64,
        status: String,
        coupling: Option<serde_json::Value>,
    ) -> anyhow::Result<FemSummary> {
        let infos: Vec<ProbeInfo<'_>> = s
            .probes
            .iter()
            .map(|p| ProbeInfo {
                name: &p.name,
                kind: p.kind,
                analytic: p.analytic,
            })
            .collect();
        let (analytic, probe_errors) = compare_probes(
            &s.base.case,
            &infos,
            &s.base.references,
            out,
            &self.history_t,
            &self.history,
        );
        let mesh = solid.mesh();
        let summary = FemSummary {
            case: s.base.case.name.clone(),
            status,
            solver: format!("fem-solid {}", env!("CARGO_PKG_VERSION")),
            dimension: D,
            order: s.fem.order.unwrap(),
            law: s.fem.law.unwrap(),
            element_size: s.fem.element_size.unwrap(),
            dx: s.fem.interface_spacing.unwrap(),
            elements: mesh.elements.len(),
            nodes: mesh.nodes.len(),
            free_dofs: solid.free_dofs(),
            nonzeros: solid.nonzeros(),
            material: s.base.params.material,
            mass: solid.total_mass(),
            steps: self.steps,
            time_step,
            simulated_time: self.t,
            wall_time_s: self.start.elapsed().as_secs_f64(),
            step_time_s: self.step_time,
            steps_per_second: self.steps as f64 / self.step_time.max(1e-12),
            newton: NewtonStats {
                mean: solid.newton_total as f64 / (self.steps.max(1)) as f64,
                max: solid.newton_max,
            },
            factorizations: solid.factorizations,
            kinetic_energy: solid.kinetic_energy(),
            analytic,
            probe_errors,
            coupling,
        };
        let json = serde_json::to_string_pretty(&summary)?;
        write_atomic(&out.join("summary.json"), json.as_bytes()).context("writing summary.json")?;
        tracing::info!(
            "{}: {} steps to t = {:.4} s in {:.1} s ({:.1} steps/s, {:.2} Newton iterations per step), {} outputs in {}",
            summary.case,
            summary.steps,
            summary.simulated_time,
            summary.wall_time_s,
            summary.steps_per_second,
            summary.newton.mean,
            self.pvd.len(),
            out.display()
        );
        Ok(summary)
    }
}

/// Logs what the setup resolved to.
pub fn log_setup<const D: usize>(s: &FemSetup<D>, solid: &FemSolid) {
    let m = solid.mesh();
    tracing::info!(
        "{}: {} {} elements of order {} ({} nodes, {} clamped, {} free dofs, {} non-zeros), element size {:.4e} m, {:?} law",
        s.base.case.name,
        m.elements.len(),
        if D == 2 { "quadrilateral" } else { "hexahedral" },
        s.fem.order.unwrap(),
        m.nodes.len(),
        m.fixed.iter().filter(|f| **f).count(),
        solid.free_dofs(),
        solid.nonzeros(),
        s.fem.element_size.unwrap(),
        s.fem.law.unwrap()
    );
    if !s.not_applying.is_empty() {
        tracing::info!(
            "not applying to the finite-element solid (the SPH solid's numerics, left alone): {}",
            s.not_applying.join(", ")
        );
    }
}

/// The case hash a checkpoint must match: the physics of `[solid]`, `[solid.fem]` included.
pub fn case_hash<const D: usize>(s: &FemSetup<D>) -> String {
    solid_solver::checkpoint::case_hash(&s.base.case)
}

/// Runs a checked case to its end time, writing into `out`; with `restart` (a resolved checkpoint),
/// continues from it, appending to the outputs in `out`. SIGINT / SIGTERM end the run at the next step
/// with a last output, a checkpoint and the summary.
pub fn run<const D: usize>(
    s: &FemSetup<D>,
    source: &Path,
    out: &Path,
    restart: Option<&Path>,
) -> anyhow::Result<FemSummary> {
    let (probe_every, out_every, ckpt_every) = s.schedule();
    let dt = s.fem.time_step.unwrap();
    let hash = case_hash(s);
    let mut solid = build_solid(s)?;
    let mut rec = match restart {
        None => Recorder::open(s, source, out)?,
        Some(c) => {
            let (ls, window) = ckpt::read(c, &hash, &mut solid)?;
            if window.is_some() {
                bail!(
                    "checkpoint {} is of a coupled run; restart it with coupler run --restart",
                    c.display()
                );
            }
            if ls.t >= s.base.case.end_time {
                bail!(
                    "checkpoint {} is at t = {} s, not before end_time = {} s: nothing to continue (raise --end-time)",
                    c.display(),
                    ls.t,
                    s.base.case.end_time
                );
            }
            tracing::info!(
                "restarting from {} at t = {} s, step {}",
                c.display(),
                ls.t,
                ls.steps
            );
            Recorder::resume(s, source, out, &ls)?
        }
    };
    log_setup(s, &solid);
    let end = s.base.case.end_time;
    let total = ((end / dt) - 1e-9).ceil().max(0.0) as u64;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handler")?;
    }
    let save = |solid: &FemSolid, rec: &Recorder| -> anyhow::Result<()> {
        let name = format!("{}_{:010}.ckpt", ckpt::PREFIX, rec.steps);
        let p = ckpt::write(out, &name, None, &hash, solid, &rec.loop_state(solid))?;
        tracing::info!("checkpoint {} at t = {} s", p.display(), rec.t);
        Ok(())
    };
    let mut progress = Progress::new(end);
    let first = rec.steps;
    let result: anyhow::Result<()> = (|| {
        if first == 0 {
            rec.sample(s, &solid, 0.0)?;
            rec.output(out, &solid, 0.0)?;
        }
        for k in first + 1..=total {
            if stop.load(Ordering::Relaxed) {
                let t = rec.t;
                rec.output(out, &solid, t)?;
                save(&solid, &rec)?;
                bail!("interrupted by a signal at step {}, t = {:.6} s; outputs up to here are intact", rec.steps, t);
            }
            let t0 = Instant::now();
            solid
                .step(dt)
                .with_context(|| format!("step {k} (t = {:.6} s)", k as f64 * dt))?;
            rec.step_time += t0.elapsed().as_secs_f64();
            rec.steps = k;
            rec.t = k as f64 * dt;
            if k % probe_every == 0 {
                let t = rec.t;
                rec.sample(s, &solid, t)?;
            }
            if k % out_every == 0 || k == total {
                let t = rec.t;
                rec.output(out, &solid, t)?;
            }
            if ckpt_every.is_some_and(|e| k % e == 0) && k < total {
                save(&solid, &rec)?;
            }
            progress.update(rec.t, rec.steps);
        }
        Ok(())
    })();
    progress.finish();
    let status = match &result {
        Ok(()) => "completed".to_string(),
        Err(e) if stop.load(Ordering::Relaxed) => format!("interrupted: {e:#}"),
        Err(e) => format!("failed: {e:#}"),
    };
    if result.is_err() {
        let t = rec.t;
        let _ = rec.output(out, &solid, t);
    }
    let summary = rec.summary(s, &solid, out, dt, status, None);
    sph_core::cli::run_outcome(result, summary)
}
