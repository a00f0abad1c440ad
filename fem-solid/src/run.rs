//! The standalone loop: fixed implicit steps of `solid.fem.time_step` (probe and output times are whole
//! numbers of steps, so they are hit exactly), probes interpolated at their points, mesh outputs, and the
//! summary with the errors against the references (the outputs and comparisons every solid shares,
//! `solid_core::record`).
//!
//! Output folder: `case.toml`, `solid/solid_<n>.vtu` + `solid.pvd` (the mesh: cells with stress),
//! `probes.csv`, `summary.json`, `<probe>.png`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;
use solid_core::case::SolidProbeKind;
use solid_core::checkpoint::{check_standalone, Hashes, LoopState};
use solid_core::material::Material;
use solid_core::record::{
    write_summary_json, AnalyticMap, ErrorMap, OwnSection, ProbeInfo, Recorder,
};
use spillway_infra::io::progress::Progress;

use crate::case::FemLaw;
use crate::checkpoint as ckpt;
use crate::output::write_mesh;
use crate::setup::{FemProbe, FemSetup};
use crate::solver::FemSolid;

/// The solver's name in outputs.
pub const SOLVER: &str = "fem-solid";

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

/// The output folder `results/<name>` unless `out` is given (every solid's rule).
pub fn out_dir<const D: usize>(out: &Option<PathBuf>, s: &FemSetup<D>) -> PathBuf {
    s.base.out_dir(out)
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

/// Every probe's value now.
pub fn probe_values<const D: usize>(s: &FemSetup<D>, solid: &FemSolid) -> Vec<f64> {
    s.probes.iter().map(|p| sample(p, solid)).collect()
}

/// `[solid.fem]` with its defaults, for `case.toml`.
pub fn own_section<const D: usize>(s: &FemSetup<D>) -> OwnSection {
    toml::Value::try_from(&s.fem).ok().map(|v| ("fem", v))
}

/// Opens the outputs of a run of `s` in `out`, or continues them at the checkpoint's `resume`.
pub fn recorder<const D: usize>(
    s: &FemSetup<D>,
    source: &Path,
    out: &Path,
    resume: Option<LoopState>,
) -> anyhow::Result<Recorder> {
    match resume {
        None => Recorder::open(&s.base, &own_section(s), SOLVER, source, out),
        Some(ls) => Recorder::resume(&s.base, &own_section(s), SOLVER, source, out, ls),
    }
}

/// Compares, plots and writes `summary.json`.
pub fn write_summary<const D: usize>(
    s: &FemSetup<D>,
    solid: &FemSolid,
    rec: &Recorder,
    out: &Path,
    time_step: f64,
    status: String,
    coupling: Option<serde_json::Value>,
) -> anyhow::Result<FemSummary> {
    let infos = s.probes.iter().map(|p| ProbeInfo {
        name: &p.name,
        kind: p.kind,
        analytic: p.analytic,
    });
    let (analytic, probe_errors) = rec.compare(&s.base, infos, out);
    let mesh = solid.mesh();
    let steps = rec.ls.steps;
    let summary = FemSummary {
        case: s.base.case.name.clone(),
        status,
        solver: format!("{SOLVER} {}", env!("CARGO_PKG_VERSION")),
        dimension: D,
        order: s.fem.order.unwrap(),
        law: s.fem.law.unwrap(),
        element_size: s.fem.element_size.unwrap(),
        dx: s.fem.interface_spacing.unwrap(),
        elements: mesh.elements.len(),
        nodes: mesh.nodes.len(),
        free_dofs: solid.free_dofs(),
        nonzeros: solid.nonzeros(),
        material: s.base.material,
        mass: solid.total_mass(),
        steps,
        time_step,
        simulated_time: rec.ls.t,
        wall_time_s: rec.start.elapsed().as_secs_f64(),
        step_time_s: rec.step_time,
        steps_per_second: steps as f64 / rec.step_time.max(1e-12),
        newton: NewtonStats {
            mean: solid.newton_total as f64 / (steps.max(1)) as f64,
            max: solid.newton_max,
        },
        factorizations: solid.factorizations,
        kinetic_energy: solid.kinetic_energy(),
        analytic,
        probe_errors,
        coupling,
    };
    write_summary_json(out, &summary)?;
    tracing::info!(
        "{}: {} steps to t = {:.4} s in {:.1} s ({:.1} steps/s, {:.2} Newton iterations per step), {} outputs in {}",
        summary.case,
        summary.steps,
        summary.simulated_time,
        summary.wall_time_s,
        summary.steps_per_second,
        summary.newton.mean,
        rec.pvd.len(),
        out.display()
    );
    Ok(summary)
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
    s.base.note_other_sections(SOLVER);
}

/// The identity of fem-solid's checkpoints for `s`: the physics of `[solid]` with `[solid.fem]`, and the
/// mesh.
pub fn hashes<const D: usize>(s: &FemSetup<D>) -> Hashes {
    let section = toml::to_string(&s.fem).unwrap_or_default();
    solid_core::checkpoint::hashes(
        ckpt::PARTICIPANT,
        solid_core::checkpoint::case_hash(&s.base.case, Some(&section)),
        ckpt::mesh_hash(&s.mesh),
    )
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
    let hashes = hashes(s);
    let mut solid = build_solid(s)?;
    let mut rec = match restart {
        None => recorder(s, source, out, None)?,
        Some(c) => {
            let (ls, window) = ckpt::read(c, &hashes.id(), &mut solid)?;
            check_standalone(&ls, window, c, s.base.case.end_time)?;
            tracing::info!(
                "restarting from {} at t = {} s, step {}",
                c.display(),
                ls.t,
                ls.steps
            );
            recorder(s, source, out, Some(ls))?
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
        let p = ckpt::write(out, &hashes.id(), None, &rec.ls, solid)?;
        tracing::info!("checkpoint {} at t = {} s", p.display(), rec.ls.t);
        Ok(())
    };
    let mut progress = Progress::new(end);
    let first = rec.ls.steps;
    let result: anyhow::Result<()> = (|| {
        if first == 0 {
            rec.sample(0.0, &probe_values(s, &solid))?;
            rec.output(out, 0.0, |p| write_mesh(p, &solid))?;
        }
        for k in first + 1..=total {
            if stop.load(Ordering::Relaxed) {
                let t = rec.ls.t;
                rec.output(out, t, |p| write_mesh(p, &solid))?;
                save(&solid, &rec)?;
                anyhow::bail!("interrupted by a signal at step {}, t = {:.6} s; outputs up to here are intact", rec.ls.steps, t);
            }
            let t0 = Instant::now();
            solid
                .step(dt)
                .with_context(|| format!("step {k} (t = {:.6} s)", k as f64 * dt))?;
            rec.stepped(dt, t0.elapsed().as_secs_f64());
            rec.ls.t = k as f64 * dt;
            let t = rec.ls.t;
            if k % probe_every == 0 {
                rec.sample(t, &probe_values(s, &solid))?;
            }
            if k % out_every == 0 || k == total {
                rec.output(out, t, |p| write_mesh(p, &solid))?;
            }
            if ckpt_every.is_some_and(|e| k % e == 0) && k < total {
                save(&solid, &rec)?;
            }
            progress.update(rec.ls.t, rec.ls.steps);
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
        let t = rec.ls.t;
        let _ = rec.output(out, t, |p| write_mesh(p, &solid));
    }
    let summary = write_summary(s, &solid, &rec, out, dt, status, None);
    spillway_infra::cli::run_outcome(result, summary)
}
