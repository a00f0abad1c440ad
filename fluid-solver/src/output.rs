//! A run's output folder: `case.toml`, `fluid/*.vtu` + `fluid.pvd`, `probes.csv`, `summary.json` and a
//! PNG per probe with reference data.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;
use sph_core::to_xyz;
use spillway_infra::io::probes_csv::ProbeCsv;
use spillway_infra::io::pvd::PvdSeries;
use spillway_infra::io::reference::ErrorStats;
use spillway_infra::io::vtu::{write_pvtu, write_vtu, Field};

use crate::backend::FluidBackend;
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
        let name = format!("fluid_{:05}.vtu", self.count);
        write_piece(
            &self.dir.join("fluid").join(&name),
            fluid,
            0..fluid.len(),
            walls,
            (0..walls.len()).map(|k| (k, k as u32)),
        )?;
        self.pvd.push(t, &format!("fluid/{name}"))?;
        self.count += 1;
        Ok(())
    }

    /// The particle output of `backend` at time `t`: one VTU piece per rank and a `.pvtu` naming them
    /// where the backend writes pieces (`FluidBackend::write_pieces`), else its state in one file.
    pub fn write_output<const D: usize, B: FluidBackend<D>>(
        &mut self,
        t: f64,
        backend: &mut B,
    ) -> anyhow::Result<()> {
        let stem = format!("fluid_{:05}", self.count);
        let dir = self.dir.join("fluid");
        let Some(pieces) = backend.write_pieces(&dir.join(&stem)) else {
            // a restart from an earlier checkpoint rewrites this output: the pieces of a run on
            // ranks before it would otherwise stay beside the new file
            remove_pieces(&dir, &stem, 0);
            let _ = std::fs::remove_file(dir.join(format!("{stem}.pvtu")));
            let (f, w) = backend.state();
            return self.write_particles(t, f, w);
        };
        let pieces = pieces?;
        // the same, after a run on more ranks or without pieces
        remove_pieces(&dir, &stem, pieces);
        let _ = std::fs::remove_file(dir.join(format!("{stem}.vtu")));
        let names: Vec<String> = (0..pieces).map(|k| piece_name(&stem, k)).collect();
        let name = format!("{stem}.pvtu");
        write_pvtu(&dir.join(&name), &fields(&Arrays::default()), &names)?;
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

/// Removes the pieces `from..` of output `stem` in `dir` that an earlier run left (a run on more
/// ranks, restarted from an earlier checkpoint on fewer); a piece that cannot be removed stays, since
/// no `.pvtu` names it.
fn remove_pieces(dir: &Path, stem: &str, from: usize) {
    let mut k = from;
    while std::fs::remove_file(dir.join(piece_name(stem, k))).is_ok() {
        k += 1;
    }
}

/// The file of rank `rank`'s piece of output `stem` (`fluid_00003_r2.vtu`).
pub fn piece_name(stem: &str, rank: usize) -> String {
    format!("{stem}_r{rank}.vtu")
}

/// One particle output's arrays, fluid then walls.
#[derive(Default)]
struct Arrays {
    pts: Vec<[f32; 3]>,
    vel: Vec<[f32; 3]>,
    p: Vec<f32>,
    rho: Vec<f32>,
    id: Vec<u32>,
    kind: Vec<u32>,
}

fn fields(a: &Arrays) -> [Field<'_>; 5] {
    [
        Field::Vector("velocity", &a.vel),
        Field::Scalar("pressure", &a.p),
        Field::Scalar("density", &a.rho),
        Field::UInt("id", &a.id),
        Field::UInt("kind", &a.kind),
    ]
}

/// Writes the fluid particles `fluid_at` of `fluid` and the wall particles `walls_at` of `walls` (each
/// with the id it has among all walls) to `path`: `kind` 0 for the fluid, 1 for the walls. A whole
/// output, or one rank's piece of one.
pub fn write_piece<const D: usize>(
    path: &Path,
    fluid: &FluidState<D>,
    fluid_at: impl Iterator<Item = usize>,
    walls: &WallState<D>,
    walls_at: impl Iterator<Item = (usize, u32)>,
) -> std::io::Result<()> {
    let mut a = Arrays::default();
    for i in fluid_at {
        a.pts.push(to_xyz(&fluid.pos[i]));
        a.vel.push(to_xyz(&fluid.vel[i]));
        a.p.push(fluid.p[i]);
        a.rho.push(fluid.rho[i]);
        a.id.push(fluid.id[i]);
        a.kind.push(0);
    }
    for (k, id) in walls_at {
        a.pts.push(to_xyz(&walls.pos[k]));
        a.vel.push(to_xyz(&walls.vel[k]));
        a.p.push(walls.p[k]);
        a.rho.push(walls.rho[k]);
        a.id.push(id);
        a.kind.push(1);
    }
    write_vtu(path, &a.pts, &fields(&a))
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
