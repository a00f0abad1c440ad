//! A run's output folder: `case.toml`, `fluid/*.vtu` + `fluid.pvd`, `probes.csv`, `summary.json` and a
//! PNG per probe with reference data.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;
use sph_core::to_xyz;
use spillway_infra::io::probes_csv::ProbeCsv;
use spillway_infra::io::pvd::PvdSeries;
use spillway_infra::io::reference::ErrorStats;
use spillway_infra::io::vtu::{write_vtu, Field};

use crate::case::FluidCase;
use crate::state::{FluidState, WallState};

/// The writers of one run.
pub struct Outputs {
    dir: PathBuf,
    pvd: PvdSeries,
    probes: ProbeCsv,
    count: usize,
}

impl Outputs {
    /// Creates `dir` (and `dir/fluid`), writes `case.toml` and the header of `probes.csv`.
    pub fn create(
        dir: &Path,
        case: &FluidCase,
        source: &Path,
        probe_names: &[String],
    ) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir.join("fluid"))
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        write_case(dir, case, source)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            pvd: PvdSeries::new(&dir.join("fluid.pvd")),
            probes: ProbeCsv::create(&dir.join("probes.csv"), probe_names)?,
            count: 0,
        })
    }

    /// Continues the outputs in `dir` after a restart at time `t`: `case.toml` rewritten, the PVD series
    /// and `probes.csv` kept up to `t` (later entries, from a run that went on past its checkpoint, are
    /// dropped). Returns the probe history kept.
    pub fn resume(
        dir: &Path,
        case: &FluidCase,
        source: &Path,
        probe_names: &[String],
        t: f64,
    ) -> anyhow::Result<(Self, Vec<f64>, Vec<Vec<f64>>)> {
        let tol = 1e-12 * t.abs().max(1.0);
        let pvd = PvdSeries::resume(&dir.join("fluid.pvd"), t + tol)
            .with_context(|| format!("reading {}", dir.join("fluid.pvd").display()))?;
        let (probes, ts, vals) = ProbeCsv::resume(&dir.join("probes.csv"), probe_names, t + tol)
            .with_context(|| format!("reading {}", dir.join("probes.csv").display()))?;
        write_case(dir, case, source)?;
        let count = pvd.len();
        Ok((
            Self {
                dir: dir.to_path_buf(),
                pvd,
                probes,
                count,
            },
            ts,
            vals,
        ))
    }

    /// The output folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes one particle output at time `t` (fluid and walls in one file, `kind` 0 = fluid, 1 = wall).
    pub fn write_particles<const D: usize>(
        &mut self,
        t: f64,
        fluid: &FluidState<D>,
        walls: &WallState<D>,
    ) -> anyhow::Result<()> {
        let n = fluid.len() + walls.len();
        let mut pts = Vec::with_capacity(n);
        let mut vel = Vec::with_capacity(n);
        let mut p = Vec::with_capacity(n);
        let mut rho = Vec::with_capacity(n);
        let mut id = Vec::with_capacity(n);
        let mut kind = Vec::with_capacity(n);
        for i in 0..fluid.len() {
            pts.push(to_xyz(&fluid.pos[i]));
            vel.push(to_xyz(&fluid.vel[i]));
            p.push(fluid.p[i]);
            rho.push(fluid.rho[i]);
            id.push(fluid.id[i]);
            kind.push(0u32);
        }
        for i in 0..walls.len() {
            pts.push(to_xyz(&walls.pos[i]));
            vel.push(to_xyz(&walls.vel[i]));
            p.push(walls.p[i]);
            rho.push(walls.rho[i]);
            id.push(i as u32);
            kind.push(1u32);
        }
        let name = format!("fluid_{:05}.vtu", self.count);
        write_vtu(
            &self.dir.join("fluid").join(&name),
            &pts,
            &[
                Field::Vector("velocity", &vel),
                Field::Scalar("pressure", &p),
                Field::Scalar("density", &rho),
                Field::UInt("id", &id),
                Field::UInt("kind", &kind),
            ],
        )?;
        self.pvd.push(t, &format!("fluid/{name}"))?;
        self.count += 1;
        Ok(())
    }

    /// Appends one probe sample.
    pub fn write_probes(&mut self, t: f64, values: &[f64]) -> anyhow::Result<()> {
        self.probes.row(t, values)?;
        Ok(())
    }

    /// Number of particle outputs written.
    pub fn particle_outputs(&self) -> usize {
        self.count
    }
}

/// Writes `dir/case.toml`: the resolved case with a provenance comment.
fn write_case(dir: &Path, case: &FluidCase, source: &Path) -> anyhow::Result<()> {
    let toml = toml::to_string_pretty(case).context("serialising the resolved case")?;
    let header = format!(
        "# The case as run by fluid-solver {}, defaults filled in.\n# Source: {}\n\n",
        env!("CARGO_PKG_VERSION"),
        source.display()
    );
    std::fs::write(dir.join("case.toml"), header + &toml)?;
    Ok(())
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
    /// Backend description.
    pub backend: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Spacing, m.
    pub dx: f64,
    /// Smoothing length, m.
    pub h: f64,
    /// Sound speed, m/s.
    pub c0: f64,
    /// Particle mass, kg.
    pub particle_mass: f64,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// Wall particles.
    pub wall_particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached, s.
    pub simulated_time: f64,
    /// Wall-clock time of the stepping loop (outputs included), s.
    pub wall_time_s: f64,
    /// Wall-clock time in steps only (outputs and probes excluded), s.
    pub step_time_s: f64,
    /// `(fluid + wall) * steps / step_time_s`.
    pub particle_steps_per_second: f64,
    /// `fluid * steps / step_time_s`.
    pub fluid_particle_steps_per_second: f64,
    /// Smallest and largest time step, s.
    pub dt_range: [f64; 2],
    /// Relative change of the fluid mass inside the domain (particles that left it count as lost).
    pub mass_error: f64,
    /// Fluid particles outside the domain at the end.
    pub particles_outside_domain: usize,
    /// Largest `rho/rho0 - 1` at the end (compressibility check: WCSPH aims at about 1%).
    pub max_density_deviation: f64,
    /// Errors of each probe against its reference data.
    pub probe_errors: std::collections::BTreeMap<String, Vec<ErrorStats>>,
    /// A participant's coupling record (interface timings, windows); absent in standalone runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupling: Option<serde_json::Value>,
}
