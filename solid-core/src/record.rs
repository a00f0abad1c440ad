//! What every solid solver records: the output folder (`case.toml` with every default filled in,
//! `solid/*.vtu` + `solid.pvd`, `probes.csv` with `t` first), the probe samples kept for the summary,
//! the loop's counters, and the comparison of each probe with its references and analytic solutions
//! (the summary's `analytic` and `probe_errors`, a PNG per probe). A restart continues the same files.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;
use spillway_infra::io::plot::plot_probe_file;
use spillway_infra::io::probes_csv::ProbeCsv;
use spillway_infra::io::pvd::PvdSeries;
use spillway_infra::io::reference::{errors_against, ErrorStats, ReferenceSeries};

use crate::analytic::{measure_oscillation, measure_periodic, Oscillation, Periodic};
use crate::case::{SolidCase, SolidProbeKind};
use crate::checkpoint::LoopState;
use crate::setup::{ResolvedAnalytic, SolidBase};

/// Writes `summary` as `out/summary.json` (atomically: a reader never sees half of it).
pub fn write_summary_json<T: Serialize>(out: &Path, summary: &T) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(summary)?;
    spillway_infra::io::atomic::write_atomic(&out.join("summary.json"), json.as_bytes())
        .context("writing summary.json")
}

/// A solver's own section to write into `case.toml` beside the shared keys: (key under `[solid]`, its
/// value with defaults filled).
pub type OwnSection = Option<(&'static str, toml::Value)>;

/// Writes `out/case.toml`: the case as run, defaults filled in (the solver's own section too).
fn write_case(
    case: &SolidCase,
    section: &OwnSection,
    solver: &str,
    source: &Path,
    out: &Path,
) -> anyhow::Result<()> {
    let mut value = toml::Value::try_from(case).context("serialising the resolved case")?;
    if let (Some((key, v)), Some(solid)) = (
        section,
        value.get_mut("solid").and_then(|s| s.as_table_mut()),
    ) {
        solid.insert(key.to_string(), v.clone());
    }
    let toml = toml::to_string_pretty(&value).context("serialising the resolved case")?;
    let header = format!(
        "# The case as run by {solver} {}, defaults filled in.\n# Source: {}\n\n",
        env!("CARGO_PKG_VERSION"),
        source.display()
    );
    std::fs::write(out.join("case.toml"), header + &toml)?;
    Ok(())
}

/// The outputs of a solid run and what its loop has recorded.
pub struct Recorder {
    /// `probes.csv`.
    pub csv: ProbeCsv,
    /// `solid.pvd`.
    pub pvd: PvdSeries,
    /// Probe sample times, s.
    pub history_t: Vec<f64>,
    /// Probe values, per probe.
    pub history: Vec<Vec<f64>>,
    /// The loop's counters (time, steps, schedules, step range, last output): what a checkpoint keeps.
    pub ls: LoopState,
    /// When the loop started.
    pub start: Instant,
    /// Time in steps, s.
    pub step_time: f64,
}

impl Recorder {
    /// Creates `out` and `out/solid`, writes `case.toml` (`solver` names the program), and
    /// opens `probes.csv` and `solid.pvd`.
    pub fn open<const D: usize>(
        base: &SolidBase<D>,
        section: &OwnSection,
        solver: &str,
        source: &Path,
        out: &Path,
    ) -> anyhow::Result<Self> {
        std::fs::create_dir_all(out.join("solid"))
            .with_context(|| format!("cannot create the output folder {}", out.display()))?;
        write_case(&base.case, section, solver, source, out)?;
        let names: Vec<String> = base.probes.iter().map(|p| p.name.clone()).collect();
        Ok(Self {
            csv: ProbeCsv::create(&out.join("probes.csv"), &names)?,
            pvd: PvdSeries::new(&out.join("solid.pvd")),
            history_t: Vec::new(),
            history: vec![Vec::new(); base.probes.len()],
            ls: LoopState {
                dt_range: [f64::INFINITY, 0.0],
                ..Default::default()
            },
            start: Instant::now(),
            step_time: 0.0,
        })
    }

    /// Continues the outputs of `out` at the checkpoint's loop state `ls`: `solid.pvd` and `probes.csv`
    /// keep their entries up to `ls.t` (later ones, from after the checkpoint, are dropped), `case.toml`
    /// is rewritten; the probe samples kept go to the summary.
    pub fn resume<const D: usize>(
        base: &SolidBase<D>,
        section: &OwnSection,
        solver: &str,
        source: &Path,
        out: &Path,
        ls: LoopState,
    ) -> anyhow::Result<Self> {
        let t = ls.t;
        let tol = 1e-12 * t.abs().max(1.0);
        let pvd = PvdSeries::resume(&out.join("solid.pvd"), t + tol)
            .with_context(|| format!("reading {}", out.join("solid.pvd").display()))?;
        let names: Vec<String> = base.probes.iter().map(|p| p.name.clone()).collect();
        let (csv, history_t, history) = ProbeCsv::resume(&out.join("probes.csv"), &names, t + tol)
            .with_context(|| format!("reading {}", out.join("probes.csv").display()))?;
        write_case(&base.case, section, solver, source, out)?;
        Ok(Self {
            csv,
            pvd,
            history_t,
            history,
            ls,
            start: Instant::now(),
            step_time: 0.0,
        })
    }

    /// One probe row at `t` (`probes.csv`, the summary's history, the probe counter).
    pub fn sample(&mut self, t: f64, values: &[f64]) -> anyhow::Result<()> {
        self.csv.row(t, values)?;
        self.history_t.push(t);
        for (h, v) in self.history.iter_mut().zip(values) {
            h.push(*v);
        }
        self.ls.k_probe += 1;
        Ok(())
    }

    /// An output at `t` as `solid/solid_<n>.vtu` (`n` the series' length), written by `write`, unless
    /// one was written at `t` already; added to `solid.pvd`.
    pub fn output(
        &mut self,
        out: &Path,
        t: f64,
        write: impl FnOnce(&Path) -> std::io::Result<()>,
    ) -> anyhow::Result<()> {
        if self.ls.last_output == Some(t) {
            return Ok(());
        }
        let name = format!("solid_{:05}.vtu", self.pvd.len());
        write(&out.join("solid").join(&name)).with_context(|| format!("writing {name}"))?;
        self.pvd.push(t, &format!("solid/{name}"))?;
        self.ls.last_output = Some(t);
        Ok(())
    }

    /// Records one step of `dt` that took `secs` of wall time.
    pub fn stepped(&mut self, dt: f64, secs: f64) {
        self.ls.steps += 1;
        self.step_time += secs;
        self.ls.dt_range = [self.ls.dt_range[0].min(dt), self.ls.dt_range[1].max(dt)];
    }

    /// Compares the recorded probes with their references and analytic solutions and plots them
    /// ([`compare_probes`]).
    pub fn compare<'a, const D: usize>(
        &self,
        base: &SolidBase<D>,
        probes: impl IntoIterator<Item = ProbeInfo<'a>>,
        out: &Path,
    ) -> (AnalyticMap, ErrorMap) {
        let probes: Vec<ProbeInfo<'a>> = probes.into_iter().collect();
        compare_probes(
            &base.case,
            &probes,
            &base.references,
            out,
            &self.history_t,
            &self.history,
        )
    }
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
    /// Periodic: the measured mean, amplitude and frequency against published ones.
    Periodic {
        /// Measured over `t >= from`.
        measured: Periodic,
        /// Published mean, SI.
        reference_mean: f64,
        /// Published amplitude, SI.
        reference_amplitude: f64,
        /// Published frequency, Hz.
        #[serde(skip_serializing_if = "Option::is_none")]
        reference_frequency: Option<f64>,
        /// `measured / published - 1`.
        mean_rel_error: f64,
        /// `measured / published - 1`.
        amplitude_rel_error: f64,
        /// `measured / published - 1`.
        #[serde(skip_serializing_if = "Option::is_none")]
        frequency_rel_error: Option<f64>,
        /// Where the published numbers come from.
        source: String,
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

impl<'a> From<&'a crate::setup::ResolvedProbe> for ProbeInfo<'a> {
    fn from(p: &'a crate::setup::ResolvedProbe) -> Self {
        Self {
            name: &p.name,
            kind: p.kind,
            analytic: p.analytic,
        }
    }
}

/// What [`compare_probes`] needs of a probe.
pub struct ProbeInfo<'a> {
    /// Column name.
    pub name: &'a str,
    /// What it measures.
    pub kind: SolidProbeKind,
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
    case: &SolidCase,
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
        if let Some(ResolvedAnalytic::Periodic {
            mean,
            amplitude,
            frequency,
            from,
        }) = probe.analytic
        {
            let measured = measure_periodic(history_t, &history[k], from);
            let source = specs[k]
                .periodic
                .as_ref()
                .map(|r| r.source.clone())
                .unwrap_or_default();
            // the published band, drawn as its two edges over the measured interval
            for (label, v) in [
                ("mean + amplitude", mean + amplitude),
                ("mean - amplitude", mean - amplitude),
            ] {
                let t: Vec<f64> = history_t.iter().copied().filter(|t| *t >= from).collect();
                refs.push(ReferenceSeries {
                    label: format!("{label} ({source})"),
                    source: vec![source.clone()],
                    v: vec![v; t.len()],
                    compared: vec![false; t.len()],
                    t,
                });
            }
            let cmp = AnalyticComparison::Periodic {
                measured,
                reference_mean: mean,
                reference_amplitude: amplitude,
                reference_frequency: frequency,
                mean_rel_error: measured.mean / mean - 1.0,
                amplitude_rel_error: measured.amplitude / amplitude - 1.0,
                frequency_rel_error: frequency.map(|f| measured.frequency / f - 1.0),
                source,
            };
            analytic.insert(probe.name.to_string(), cmp);
        } else if let Some(a) = probe.analytic {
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
            SolidProbeKind::Displacement => "m",
            SolidProbeKind::Velocity => "m/s",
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
        ResolvedAnalytic::Periodic { .. } => unreachable!("periodic references are compared apart"),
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
