//! Checkpoints of a fluid run (`DIR/checkpoints/fluid_<step>.ckpt`, coupled `fluid_w<window>.ckpt`) in
//! the framing every solver shares (`spillway_infra::io::frame`), and restart from them.
//!
//! A checkpoint holds the complete state of the CPU backend (every particle array in its storage
//! order, the reorder phase) and of the loop (time, step and output counters, the last speed and
//! acceleration maxima that set the next step), so a restarted run is bit-identical to an uninterrupted
//! one. Its header names the participant and a hash of the case's physics: a restart with another
//! physics (anything but `name`, `end_time`, the probes and the output, probe and checkpoint intervals) is
//! refused; probes are left out of the hash because `probes.csv`'s header check refuses a change of them
//! with a clearer message.

use std::path::{Path, PathBuf};

use anyhow::bail;
use serde::{Deserialize, Serialize};
use sph_core::{Real, Vect};
use spillway_infra::io::checkpoint::{self, f32_bytes, to_f32, to_u32, u32_bytes, CheckpointError};
use spillway_infra::io::frame::{self, Identity};

use crate::case::FluidCase;
use crate::state::{FluidState, WallState};

/// File name prefix of fluid checkpoints.
pub const PREFIX: &str = "fluid";

/// The fluid loop's own fields: the last maxima that set the next step.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Maxima {
    /// Bits of the last `u_max` (f32), which sets the next step.
    pub u_max_bits: u32,
    /// Bits of the last `a_max` (f32).
    pub a_max_bits: u32,
}

/// The stepping loop's own state (the shared counters and the fluid's maxima).
pub type LoopState = frame::LoopState<Maxima>;

/// The fluid's own header fields.
#[derive(Serialize, Deserialize)]
struct FluidHeader {
    dimension: usize,
    fluid_particles: usize,
    wall_particles: usize,
    steps_since_reorder: u32,
}

/// Hash of the physics of a resolved case: the case with its name, end time, intervals and probes blanked.
pub fn case_hash(case: &FluidCase) -> String {
    let mut c = case.clone();
    c.blank_schedule();
    c.fluid.probes = None;
    // either backend continues the other's checkpoint (they hold the same state)
    c.fluid.backend = None;
    frame::text_hash(&toml::to_string(&c).unwrap_or_default())
}

fn identity(hash: &str) -> Identity<'_> {
    // the particles are rebuilt from the checkpoint itself: no geometry to compare
    Identity {
        prefix: PREFIX,
        participant: PREFIX,
        case_hash: hash,
        geometry_hash: "",
    }
}

fn vecs<const D: usize>(v: &[Vect<D>]) -> Vec<u8> {
    f32_bytes(v.iter().flat_map(|x| x.iter().copied().collect::<Vec<_>>()))
}

fn unvecs<const D: usize>(b: &[u8]) -> Vec<Vect<D>> {
    to_f32(b)
        .chunks_exact(D)
        .map(Vect::<D>::from_column_slice)
        .collect()
}

/// Writes a checkpoint into `dir/checkpoints/` (named by its step count, so names sort in time), and
/// prunes all but the newest [`frame::KEEP`].
pub fn write<const D: usize>(
    dir: &Path,
    hash: &str,
    fluid: &FluidState<D>,
    walls: &WallState<D>,
    steps_since_reorder: u32,
    state: &LoopState,
) -> anyhow::Result<PathBuf> {
    write_named(dir, None, hash, fluid, walls, steps_since_reorder, state)
}

/// As [`write`], recording the coupled run's window boundary `window` (a coupled participant's
/// checkpoints are `fluid_w<window>.ckpt`, see `docs/interface.md`).
pub fn write_named<const D: usize>(
    dir: &Path,
    window: Option<u64>,
    hash: &str,
    fluid: &FluidState<D>,
    walls: &WallState<D>,
    steps_since_reorder: u32,
    state: &LoopState,
) -> anyhow::Result<PathBuf> {
    let header = FluidHeader {
        dimension: D,
        fluid_particles: fluid.len(),
        wall_particles: walls.len(),
        steps_since_reorder,
    };
    let f = fluid;
    let w = walls;
    let sections = vec![
        ("fluid.pos", vecs(&f.pos)),
        ("fluid.vel", vecs(&f.vel)),
        ("fluid.acc", vecs(&f.acc)),
        ("fluid.rho", f32_bytes(f.rho.iter().copied())),
        ("fluid.drho", f32_bytes(f.drho.iter().copied())),
        ("fluid.p", f32_bytes(f.p.iter().copied())),
        ("fluid.id", u32_bytes(f.id.iter().copied())),
        ("fluid.neighbours", u32_bytes(f.neighbours.iter().copied())),
        ("walls.pos", vecs(&w.pos)),
        ("walls.vel", vecs(&w.vel)),
        ("walls.acc", vecs(&w.acc)),
        ("walls.rho", f32_bytes(w.rho.iter().copied())),
        ("walls.drho", f32_bytes(w.drho.iter().copied())),
        ("walls.p", f32_bytes(w.p.iter().copied())),
        ("walls.wall_sum", f32_bytes(w.wall_sum.iter().copied())),
        ("walls.vel_visc", vecs(&w.vel_visc)),
    ];
    frame::write(dir, &identity(hash), window, state, &header, &sections)
}

/// The checkpoint that `--restart ARG` names: `latest` (the newest in `out/checkpoints`), a folder (its
/// newest) or a file.
pub fn resolve(arg: &str, out: &Path) -> Result<PathBuf, CheckpointError> {
    checkpoint::resolve(arg, out, PREFIX)
}

/// A restored fluid state.
pub struct Restored<const D: usize> {
    /// Fluid particles.
    pub fluid: FluidState<D>,
    /// Wall particles.
    pub walls: WallState<D>,
    /// The reorder phase.
    pub steps_since_reorder: u32,
    /// The loop's state.
    pub state: LoopState,
    /// The coupled run's window boundary, for a participant's checkpoint.
    pub window: Option<u64>,
}

/// Reads `path`, checking participant, format, case physics and particle counts.
pub fn read<const D: usize>(
    path: &Path,
    hash: &str,
    n_fluid: usize,
    n_wall: usize,
) -> anyhow::Result<Restored<D>> {
    let r = frame::read::<FluidHeader, Maxima>(path, &identity(hash), |h| {
        if h.dimension != D || h.fluid_particles != n_fluid || h.wall_particles != n_wall {
            bail!(
                "holds a {}D state of {} fluid and {} wall particles; this case has {D}D, {n_fluid} and {n_wall}",
                h.dimension,
                h.fluid_particles,
                h.wall_particles
            );
        }
        Ok(())
    })?;
    let c = &r.file;
    let f32s = |name: &str| -> anyhow::Result<Vec<Real>> { Ok(to_f32(c.section(name)?)) };
    let v = |name: &str| -> anyhow::Result<Vec<Vect<D>>> { Ok(unvecs(c.section(name)?)) };
    let fluid = FluidState {
        pos: v("fluid.pos")?,
        vel: v("fluid.vel")?,
        acc: v("fluid.acc")?,
        rho: f32s("fluid.rho")?,
        drho: f32s("fluid.drho")?,
        p: f32s("fluid.p")?,
        id: to_u32(c.section("fluid.id")?),
        neighbours: to_u32(c.section("fluid.neighbours")?),
    };
    let walls = WallState {
        pos: v("walls.pos")?,
        vel: v("walls.vel")?,
        acc: v("walls.acc")?,
        rho: f32s("walls.rho")?,
        drho: f32s("walls.drho")?,
        p: f32s("walls.p")?,
        wall_sum: f32s("walls.wall_sum")?,
        vel_visc: v("walls.vel_visc")?,
        mass_scale: None,
    };
    let ok = [
        fluid.vel.len(),
        fluid.acc.len(),
        fluid.rho.len(),
        fluid.drho.len(),
        fluid.p.len(),
        fluid.id.len(),
        fluid.neighbours.len(),
    ]
    .iter()
    .all(|&l| l == n_fluid)
        && fluid.pos.len() == n_fluid
        && [
            walls.vel.len(),
            walls.acc.len(),
            walls.rho.len(),
            walls.drho.len(),
            walls.p.len(),
            walls.wall_sum.len(),
            walls.vel_visc.len(),
        ]
        .iter()
        .all(|&l| l == n_wall)
        && walls.pos.len() == n_wall;
    if !ok {
        bail!(
            "checkpoint {} is corrupt: array lengths do not match its header",
            path.display()
        );
    }
    Ok(Restored {
        fluid,
        walls,
        steps_since_reorder: r.solver.steps_since_reorder,
        state: r.state,
        window: r.window,
    })
}
