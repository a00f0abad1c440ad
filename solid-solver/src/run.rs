//! The standalone loop: steps that land exactly on probe and output times (taken from integer counters,
//! never summed), probes, particle outputs, the summary with errors against the references, and plots.
//!
//! Output folder: `case.toml` (defaults filled in), `solid/*.vtu` + `solid.pvd`, `probes.csv` (`t`
//! first), `summary.json`, `<probe>.png` for every probe with a reference, and with
//! `checkpoint_interval` `checkpoints/solid_<step>.ckpt` ([`crate::checkpoint`]; [`restart`] continues
//! from one).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{anyhow, bail, Context};
use serde::Serialize;
use sph_core::io::atomic::write_atomic;
use sph_core::io::plot::plot_probe_file;
use sph_core::io::probes_csv::ProbeCsv;
use sph_core::io::progress::Progress;
use sph_core::io::pvd::PvdSeries;
use sph_core::io::reference::{errors_against, ErrorStats, ReferenceSeries};
use sph_core::io::vtu::{write_vtu, Field};

use crate::analytic::{measure_oscillation, Oscillation};
use crate::checkpoint::{self as ckpt, LoopState};
use crate::material::Material;
use crate::setup::{ResolvedAnalytic, Setup};
use crate::solver::{von_mises, RotationStats, Solid};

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

/// The comparison of one probe with its analytic reference.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum AnalyticComparison {
    /// Free vibration: measured period and first amplitude against Euler-Bernoulli.
    FreeVibration {
        /// Measured.
        measured: Oscillation,
        /// `2 pi / omega`, s.
        analytic_period: f64,
        /// `|v0| / omega`, m.
        analytic_amplitude: f64,
        /// `measured / analytic - 1`.
        period_rel_error: f64,
        /// `measured / analytic - 1`.
        amplitude_rel_error: f64,
    },
    /// Static: the value at the end against the analytic one.
    Static {
        /// The probe's mean over the last 10% of the samples (at least one sample), SI.
        measured: f64,
        /// The analytic value, SI.
        analytic: f64,
        /// `measured / analytic - 1`.
        rel_error: f64,
        /// Largest `|value - measured|` over the last 10% of the samples: how far from rest, SI.
        residual_motion: f64,
    },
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
    pub analytic: BTreeMap<String, AnalyticComparison>,
    /// Errors of each probe against its references (analytic series included), at their points.
    pub probe_errors: BTreeMap<String, Vec<ErrorStats>>,
    /// A participant's coupling record (interface timings, windows); absent in standalone runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupling: Option<serde_json::Value>,
}

/// The output folder `results/<name>` unless `out` is given.
pub fn out_dir<const D: usize>(out: &Option<PathBuf>, s: &Setup<D>) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| Path::new("results").join(&s.case.name))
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
    let r = ckpt::read(
        checkpoint,
        &ckpt::case_hash(&setup.case),
        &ckpt::reference_hash(&setup.x0, &setup.clamped),
        D,
        setup.x0.len(),
    )?;
    if r.state.t >= setup.case.end_time {
        bail!(
            "checkpoint {} is at t = {} s, not before end_time = {} s: nothing to continue (raise --end-time)",
            checkpoint.display(),
            r.state.t,
            setup.case.end_time
        );
    }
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
    run_with(setup, source, out, Some((solid, r.state)))
}

/// Runs from the initial state of `setup`, or from the restored solid and loop state of `resume`, to
/// the case's end time. Checkpoints every `checkpoint_interval`; SIGINT / SIGTERM end the run cleanly at
/// the next step: a last output, a checkpoint, the summary (status "interrupted ...") and an error.
fn run_with<const D: usize>(
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    resume: Option<(Solid<D>, LoopState)>,
) -> anyhow::Result<Summary> {
    let case = &setup.case;
    let t_build = Instant::now();
    let (mut csv, mut pvd, mut history_t, mut history, mut solid, mut ls) = match resume {
        None => {
            let (csv, pvd) = open_outputs(setup, "solid-solver", source, out)?;
            let solid = setup.solid();
            let ls = LoopState {
                dt_range: [f64::INFINITY, 0.0],
                u_max_bits: solid.u_max().to_bits(),
                ..Default::default()
            };
            (
                csv,
                pvd,
                Vec::new(),
                vec![Vec::new(); setup.probes.len()],
                solid,
                ls,
            )
        }
        Some((solid, ls)) => {
            let (csv, pvd, t, v) = resume_outputs(setup, "solid-solver", source, out, ls.t)?;
            (csv, pvd, t, v, solid, ls)
        }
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

    let hash = ckpt::case_hash(case);
    let reference = ckpt::reference_hash(&setup.x0, &setup.clamped);
    let end = case.end_time;
    let out_every = case.output_interval;
    let probe_every = case.probe_interval.unwrap_or(out_every);
    let ckpt_every = case.checkpoint_interval;
    let mut progress = Progress::new(end);
    let start = Instant::now();
    let mut step_time = 0.0f64;
    let tol = 1e-9
        * probe_every
            .min(out_every)
            .min(ckpt_every.unwrap_or(f64::INFINITY));
    let mut u_max = f64::from_bits(ls.u_max_bits);
    let save = |solid: &Solid<D>, ls: &LoopState, u_max: f64| -> anyhow::Result<()> {
        let ls = LoopState {
            u_max_bits: u_max.to_bits(),
            ..ls.clone()
        };
        let t0 = Instant::now();
        let path = ckpt::write(out, &hash, &reference, D, &solid.state(), &ls)?;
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

    let result: anyhow::Result<()> = (|| {
        loop {
            if stop.load(Ordering::Relaxed) {
                if ls.last_output != Some(ls.t) {
                    // off the output schedule: k_out (the schedule) stays, the file count goes on
                    write_output(out, &mut pvd, ls.t, &solid)?;
                    ls.last_output = Some(ls.t);
                }
                save(&solid, &ls, u_max)?;
                bail!(
                    "interrupted by a signal at step {}, t = {:.6} s; outputs up to here are intact",
                    ls.steps,
                    ls.t
                );
            }
            let t = ls.t;
            if t + tol >= ls.k_probe as f64 * probe_every {
                let values: Vec<f64> = setup.probes.iter().map(|p| p.sample(&solid)).collect();
                csv.row(t, &values)?;
                history_t.push(t);
                for (h, v) in history.iter_mut().zip(&values) {
                    h.push(*v);
                }
                ls.k_probe += 1;
            }
            if t + tol >= ls.k_out as f64 * out_every {
                // an interrupted run may have written this very state already
                if ls.last_output != Some(t) {
                    write_output(out, &mut pvd, t, &solid)?;
                    ls.last_output = Some(t);
                }
                ls.k_out += 1;
            }
            if let Some(every) = ckpt_every {
                if t + tol >= (ls.k_ckpt + 1) as f64 * every {
                    ls.k_ckpt += 1;
                    save(&solid, &ls, u_max)?;
                }
            }
            if t + tol >= end {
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
            let dt = p.stable_dt(u_max).min(next_event - t);
            let t0 = Instant::now();
            u_max = solid.step(dt).u_max;
            step_time += t0.elapsed().as_secs_f64();
            ls.steps += 1;
            ls.t = if (next_event - t - dt).abs() <= tol {
                next_event
            } else {
                t + dt
            };
            ls.dt_range = [ls.dt_range[0].min(dt), ls.dt_range[1].max(dt)];
            if !u_max.is_finite() {
                bail!(
                    "the solid state became non-finite at step {}, t = {:.6} s; outputs up to the last one are intact",
                    ls.steps,
                    ls.t
                );
            }
            progress.update(ls.t, ls.steps);
        }
        Ok(())
    })();
    progress.finish();
    let status = match &result {
        Ok(()) => "completed".into(),
        Err(e) if stop.load(Ordering::Relaxed) => format!("interrupted: {e}"),
        Err(e) => format!("failed: {e}"),
    };
    let rec = Record {
        history_t,
        history,
        steps: ls.steps,
        t: ls.t,
        dt_range: ls.dt_range,
        start,
        step_time,
        outputs: pvd.len(),
    };
    let summary = write_summary(setup, &solid, out, &rec, status, None);
    sph_core::cli::run_outcome(result, summary)
}

/// Writes a particle output of `solid` at `t` as `solid/solid_<n>.vtu`, `n` the series' length (the
/// scheduled outputs' index in a run without interruptions), and adds it to the series.
fn write_output<const D: usize>(
    out: &Path,
    pvd: &mut PvdSeries,
    t: f64,
    solid: &Solid<D>,
) -> anyhow::Result<()> {
    let name = format!("solid_{:05}.vtu", pvd.len());
    write_particles(&out.join("solid").join(&name), solid)
        .with_context(|| format!("writing {name}"))?;
    pvd.push(t, &format!("solid/{name}"))?;
    Ok(())
}

/// Outputs continued by a restart: the probe file, the series, and the probe samples kept (times, then
/// values per probe).
pub type Resumed = (ProbeCsv, PvdSeries, Vec<f64>, Vec<Vec<f64>>);

/// Continues the outputs of `out` at time `t`: `solid.pvd` and `probes.csv` keep their entries up to
/// `t` (later ones, from after the checkpoint, are dropped), `case.toml` is rewritten. Returns the
/// probe samples kept, for the summary.
pub fn resume_outputs<const D: usize>(
    setup: &Setup<D>,
    solver: &str,
    source: &Path,
    out: &Path,
    t: f64,
) -> anyhow::Result<Resumed> {
    let tol = 1e-12 * t.abs().max(1.0);
    let pvd = PvdSeries::resume(&out.join("solid.pvd"), t + tol)
        .with_context(|| format!("reading {}", out.join("solid.pvd").display()))?;
    let names: Vec<String> = setup.probes.iter().map(|p| p.name.clone()).collect();
    let (csv, ts, vals) = ProbeCsv::resume(&out.join("probes.csv"), &names, t + tol)
        .with_context(|| format!("reading {}", out.join("probes.csv").display()))?;
    write_case(setup, solver, source, out)?;
    Ok((csv, pvd, ts, vals))
}

/// Writes `out/case.toml`: the case as run, defaults filled in.
fn write_case<const D: usize>(
    setup: &Setup<D>,
    solver: &str,
    source: &Path,
    out: &Path,
) -> anyhow::Result<()> {
    let toml = toml::to_string_pretty(&setup.case).context("serialising the resolved case")?;
    let header = format!(
        "# The case as run by {solver} {}, defaults filled in.\n# Source: {}\n\n",
        env!("CARGO_PKG_VERSION"),
        source.display()
    );
    std::fs::write(out.join("case.toml"), header + &toml)?;
    Ok(())
}

/// Creates `out` and `out/solid`, writes `case.toml`, and opens `probes.csv` and `solid.pvd`.
pub fn open_outputs<const D: usize>(
    setup: &Setup<D>,
    solver: &str,
    source: &Path,
    out: &Path,
) -> anyhow::Result<(ProbeCsv, PvdSeries)> {
    std::fs::create_dir_all(out.join("solid"))
        .with_context(|| format!("cannot create the output folder {}", out.display()))?;
    write_case(setup, solver, source, out)?;
    let names: Vec<String> = setup.probes.iter().map(|p| p.name.clone()).collect();
    let csv = ProbeCsv::create(&out.join("probes.csv"), &names)?;
    let pvd = PvdSeries::new(&out.join("solid.pvd"));
    Ok((csv, pvd))
}

/// What a stepping loop recorded, for its summary.
pub struct Record {
    /// Probe sample times, s.
    pub history_t: Vec<f64>,
    /// Probe values, per probe.
    pub history: Vec<Vec<f64>>,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached, s.
    pub t: f64,
    /// Smallest and largest step, s.
    pub dt_range: [f64; 2],
    /// When the loop started.
    pub start: Instant,
    /// Time in steps, s.
    pub step_time: f64,
    /// Particle outputs written.
    pub outputs: usize,
}

/// Compares the probes with their references, plots them and writes `summary.json` (standalone and
/// participant runs alike; `coupling` holds a participant's interface record).
pub(crate) fn write_summary<const D: usize>(
    setup: &Setup<D>,
    solid: &Solid<D>,
    out: &Path,
    rec: &Record,
    status: String,
    coupling: Option<serde_json::Value>,
) -> anyhow::Result<Summary> {
    let case = &setup.case;
    let p = solid.params();
    let (history_t, history) = (&rec.history_t, &rec.history);
    let (steps, t, step_time) = (rec.steps, rec.t, rec.step_time);
    let wall = rec.start.elapsed().as_secs_f64();
    let backend = format!("cpu (rayon, {} threads)", rayon::current_num_threads());
    let probes: Vec<ProbeInfo<'_>> = setup
        .probes
        .iter()
        .map(|p| ProbeInfo {
            name: &p.name,
            kind: p.kind,
            analytic: p.analytic,
        })
        .collect();
    let (analytic, probe_errors) =
        compare_probes(case, &probes, &setup.references, out, history_t, history);
    let summary = Summary {
        case: case.name.clone(),
        status,
        solver: format!("solid-solver {}", env!("CARGO_PKG_VERSION")),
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
        dt_range: rec.dt_range,
        rotation: solid.rotation_stats(),
        analytic,
        probe_errors,
        coupling,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    write_atomic(&out.join("summary.json"), json.as_bytes()).context("writing summary.json")?;
    tracing::info!(
        "{}: {} steps to t = {:.4} s in {:.1} s ({:.3e} particle-steps/s), {} outputs in {}",
        case.name,
        steps,
        t,
        wall,
        summary.particle_steps_per_second,
        rec.outputs,
        out.display()
    );
    Ok(summary)
}

/// What [`compare_probes`] needs of a probe.
pub struct ProbeInfo<'a> {
    /// Column name.
    pub name: &'a str,
    /// What it measures.
    pub kind: crate::case::SolidProbeKind,
    /// Its analytic reference, resolved where it samples.
    pub analytic: Option<ResolvedAnalytic>,
}

/// Analytic comparisons by probe.
pub type AnalyticMap = BTreeMap<String, AnalyticComparison>;
/// Error statistics against every reference, by probe.
pub type ErrorMap = BTreeMap<String, Vec<ErrorStats>>;

/// Compares each probe's series (`t`, `history[k]`) with its references (`references[k]`, the files of
/// `case`'s probe `k`) and its analytic reference, and plots it into `out/<probe>.png`: the summary's
/// `analytic` and `probe_errors`. Shared by both solid solvers.
pub fn compare_probes(
    case: &crate::case::SolidCase,
    probes: &[ProbeInfo<'_>],
    references: &[Vec<ReferenceSeries>],
    out: &Path,
    history_t: &[f64],
    history: &[Vec<f64>],
) -> (AnalyticMap, ErrorMap) {
    let mut analytic = BTreeMap::new();
    let mut probe_errors = BTreeMap::new();
    let specs = case.solid.probes.as_deref().unwrap_or_default();
    for (k, probe) in probes.iter().enumerate() {
        let mut refs: Vec<ReferenceSeries> = references[k].clone();
        let mut compare: Vec<ErrorStats> = errors_against(
            specs[k].references.as_deref().unwrap_or_default(),
            &refs,
            history_t,
            &history[k],
        );
        if let Some(a) = probe.analytic {
            let (series, cmp) = compare_analytic(a, history_t, &history[k]);
            compare.push(series.errors(history_t, &history[k]));
            // Plotted as markers: about 120 of them are enough to show the curve.
            let every = (series.t.len() / 120).max(1);
            let pick = |v: &[f64]| v.iter().step_by(every).copied().collect::<Vec<f64>>();
            refs.push(ReferenceSeries {
                t: pick(&series.t),
                v: pick(&series.v),
                compared: series.compared.iter().step_by(every).copied().collect(),
                ..series
            });
            analytic.insert(probe.name.to_string(), cmp);
        }
        if !compare.is_empty() {
            probe_errors.insert(probe.name.to_string(), compare);
        }
        let unit = match probe.kind {
            crate::case::SolidProbeKind::Displacement => "m",
            crate::case::SolidProbeKind::Velocity => "m/s",
        };
        plot_probe_file(
            out,
            &case.name,
            probe.name,
            unit,
            history_t,
            &history[k],
            &refs,
        );
    }
    (analytic, probe_errors)
}

/// The analytic series at the probe's sample times (for the plot and the error) and the comparison.
fn compare_analytic(
    a: ResolvedAnalytic,
    t: &[f64],
    v: &[f64],
) -> (ReferenceSeries, AnalyticComparison) {
    match a {
        ResolvedAnalytic::FreeVibration { omega, amplitude } => {
            let series = ReferenceSeries {
                label: "Euler-Bernoulli (v0/omega) sin(omega t)".into(),
                source: vec!["analytic".into()],
                t: t.to_vec(),
                v: t.iter().map(|t| amplitude * (omega * t).sin()).collect(),
                compared: vec![true; t.len()],
            };
            let measured = measure_oscillation(t, v);
            let period = 2.0 * std::f64::consts::PI / omega;
            let cmp = AnalyticComparison::FreeVibration {
                measured,
                analytic_period: period,
                analytic_amplitude: amplitude.abs(),
                period_rel_error: measured.period / period - 1.0,
                amplitude_rel_error: measured.first_amplitude / amplitude.abs() - 1.0,
            };
            (series, cmp)
        }
        ResolvedAnalytic::Static { value } => {
            let series = ReferenceSeries {
                label: "Euler-Bernoulli static deflection".into(),
                source: vec!["analytic".into()],
                t: t.to_vec(),
                v: vec![value; t.len()],
                compared: Vec::new(),
            };
            let n = v.len();
            let first_tail = n - (n / 10).max(1).min(n);
            let mut series = series;
            series.compared = (0..n).map(|k| k >= first_tail).collect();
            let tail = &v[first_tail..];
            let measured = if tail.is_empty() {
                f64::NAN
            } else {
                tail.iter().sum::<f64>() / tail.len() as f64
            };
            let residual = tail
                .iter()
                .map(|x| (x - measured).abs())
                .fold(0.0, f64::max);
            let cmp = AnalyticComparison::Static {
                measured,
                analytic: value,
                rel_error: measured / value - 1.0,
                residual_motion: residual,
            };
            (series, cmp)
        }
    }
}
