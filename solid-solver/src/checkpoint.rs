//! Checkpoints of the SPH solid (`DIR/checkpoints/solid_<step>.ckpt` standalone, `solid_w<window>.ckpt`
//! coupled) in the framing every solid shares (`solid_core::checkpoint`: participant `solid`, case and
//! geometry hashes, loop state, window), and restart from them.
//!
//! A checkpoint holds the solid's evolving state exactly (`f64` bits): positions, velocities, the
//! accelerations and rotations of the last evaluation (the next step's first half-kick and the next
//! rotation extraction's warm start), the external forces, the rotation-extraction counts, and the last
//! `u_max` that sets the next step. The reference configuration, clamped flags and neighbour lists are
//! rebuilt from the case (deterministically); the geometry hash of the rebuilt reference positions and
//! clamped flags must match the saved one.
//!
//! Sections, per particle: `solid.pos`, `solid.vel`, `solid.acc`, `solid.external` (3 `f64` each, z = 0
//! in 2D), `solid.q` (4 `f64`: quaternion `i, j, k, w`), `solid.iterations` (`u32`): 132 bytes.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use solid_core::checkpoint::{self as frame, Identity, LoopState};
use spillway_infra::io::checkpoint::{f64_bytes, to_f64, to_u32, u32_bytes};

use crate::solver::{RotationCounters, SolidState};

pub use solid_core::checkpoint::{resolve, PREFIX};

/// The participant's name in the header.
pub const PARTICIPANT: &str = "solid";

/// The SPH solid's own header fields.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct SphHeader {
    dimension: usize,
    particles: usize,
    rotation: RotationCounters,
    /// Bits of the last `u_max`, which sets the next step.
    u_max_bits: u64,
}

fn vecs(v: &[Vector3<f64>]) -> Vec<u8> {
    f64_bytes(v.iter().flat_map(|x| [x[0], x[1], x[2]]))
}

fn unvecs(b: &[u8]) -> Vec<Vector3<f64>> {
    to_f64(b)
        .chunks_exact(3)
        .map(Vector3::from_column_slice)
        .collect()
}

/// Writes a checkpoint of `solid` (dimension `dimension`, last `u_max`) into `dir/checkpoints/`, of
/// window boundary `window` in a coupled run.
pub fn write(
    dir: &Path,
    id: &Identity<'_>,
    window: Option<u64>,
    state: &LoopState,
    u_max: f64,
    dimension: usize,
    solid: &SolidState,
) -> anyhow::Result<PathBuf> {
    let header = SphHeader {
        dimension,
        particles: solid.pos.len(),
        rotation: solid.rotation,
        u_max_bits: u_max.to_bits(),
    };
    let sections = vec![
        ("solid.pos", vecs(&solid.pos)),
        ("solid.vel", vecs(&solid.vel)),
        ("solid.acc", vecs(&solid.acc)),
        ("solid.external", vecs(&solid.external)),
        ("solid.q", f64_bytes(solid.q.iter().flatten().copied())),
        (
            "solid.iterations",
            u32_bytes(solid.iterations.iter().copied()),
        ),
    ];
    frame::write(dir, id, window, state, &header, &sections)
}

/// A restored solid state and loop state.
pub struct Restored {
    /// The solid's evolving state.
    pub solid: SolidState,
    /// The loop's state.
    pub state: LoopState,
    /// The last `u_max`.
    pub u_max: f64,
    /// The coupled run's window boundary, for a participant's checkpoint.
    pub window: Option<u64>,
}

/// Reads `path`, checking format, participant, case physics, dimension, particle count and reference
/// configuration (`id`).
pub fn read(
    path: &Path,
    id: &Identity<'_>,
    dimension: usize,
    particles: usize,
) -> anyhow::Result<Restored> {
    let r = frame::read::<SphHeader, _>(path, id, |h| {
        if h.dimension != dimension || h.particles != particles {
            bail!(
                "holds a {}D solid of {} particles; this case has {dimension}D, {particles}",
                h.dimension,
                h.particles
            );
        }
        Ok(())
    })?;
    let c = &r.file;
    let v = |name: &str| -> anyhow::Result<Vec<Vector3<f64>>> { Ok(unvecs(c.section(name)?)) };
    let q: Vec<[f64; 4]> = to_f64(c.section("solid.q")?)
        .chunks_exact(4)
        .map(|q| [q[0], q[1], q[2], q[3]])
        .collect();
    let solid = SolidState {
        pos: v("solid.pos")?,
        vel: v("solid.vel")?,
        acc: v("solid.acc")?,
        external: v("solid.external")?,
        q,
        iterations: to_u32(c.section("solid.iterations")?),
        rotation: r.solver.rotation,
    };
    let ok = [
        solid.pos.len(),
        solid.vel.len(),
        solid.acc.len(),
        solid.external.len(),
        solid.q.len(),
        solid.iterations.len(),
    ]
    .iter()
    .all(|&l| l == particles);
    if !ok {
        return Err(anyhow!(
            "checkpoint {} is corrupt: array lengths do not match its header",
            path.display()
        ));
    }
    Ok(Restored {
        solid,
        u_max: f64::from_bits(r.solver.u_max_bits),
        state: r.state,
        window: r.window,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use spillway_infra::io::checkpoint::{self, CheckpointError};

    fn state(n: usize) -> SolidState {
        let v = |k: f64| -> Vec<Vector3<f64>> {
            (0..n)
                .map(|i| Vector3::new(k * i as f64 / 3.0, -0.0, 1e-300 * k))
                .collect()
        };
        SolidState {
            pos: v(1.0),
            vel: v(2.0),
            acc: v(3.0),
            external: v(4.0),
            q: (0..n).map(|i| [0.1 * i as f64, 0.0, 0.3, 0.9]).collect(),
            iterations: (0..n as u32).collect(),
            rotation: RotationCounters {
                max: 7,
                sum: u64::MAX - 3,
                count: 12,
                at_limit: 1,
            },
        }
    }

    /// The state and loop state come back bit for bit (negative zeros, subnormal-sized values, an
    /// infinite step minimum); other physics, particles, dimension or participant are refused, and a
    /// truncated file is corrupt; `resolve` finds the newest and reports a missing one.
    #[test]
    fn round_trip_and_refusals() {
        let dir = tempfile::tempdir().unwrap();
        let s = state(5);
        // the loop state's own round trip is the framing's test (spillway_infra::io::frame)
        let ls = LoopState {
            t: 0.1 + 0.2,
            steps: 42,
            dt_range: [f64::INFINITY, 1.0 / 3.0],
            ..Default::default()
        };
        let id = |case_hash, geometry_hash| Identity {
            prefix: PREFIX,
            participant: PARTICIPANT,
            case_hash,
            geometry_hash,
        };
        let p = write(dir.path(), &id("h", "r"), None, &ls, 0.57, 2, &s).unwrap();
        assert!(p.ends_with("checkpoints/solid_0000000042.ckpt"));
        assert_eq!(resolve("latest", dir.path()).unwrap(), p);
        assert_eq!(
            resolve(dir.path().to_str().unwrap(), dir.path()).unwrap(),
            p
        );
        let r = read(&p, &id("h", "r"), 2, 5).unwrap();
        assert_eq!(r.u_max, 0.57);
        assert_eq!(r.state, ls);
        assert_eq!(r.state.dt_range[0], f64::INFINITY);
        let b = |v: &[Vector3<f64>]| -> Vec<u64> {
            v.iter()
                .flat_map(|x| x.iter().map(|c| c.to_bits()))
                .collect()
        };
        assert_eq!(b(&r.solid.pos), b(&s.pos));
        assert_eq!(b(&r.solid.external), b(&s.external));
        assert_eq!(r.solid, s);
        let err = |e: anyhow::Error| format!("{e:#}");
        assert!(err(read(&p, &id("x", "r"), 2, 5).err().unwrap()).contains("other physics"));
        assert!(err(read(&p, &id("h", "x"), 2, 5).err().unwrap()).contains("another geometry"));
        assert!(err(read(&p, &id("h", "r"), 3, 5).err().unwrap()).contains("2D solid of 5"));
        assert!(err(read(&p, &id("h", "r"), 2, 6).err().unwrap()).contains("5 particles"));
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 9]).unwrap();
        let e = err(read(&p, &id("h", "r"), 2, 5).err().unwrap());
        assert!(
            e.contains("corrupt") && e.contains("solid_0000000042.ckpt"),
            "{e}"
        );
        // another participant's checkpoint
        let other = dir.path().join("fluid_1.ckpt");
        checkpoint::write(
            &other,
            "{\"participant\":\"fluid\",\"case_hash\":\"h\"}",
            &[],
        )
        .unwrap();
        assert!(
            err(read(&other, &id("h", "r"), 2, 5).err().unwrap()).contains("belongs to `fluid`")
        );
        let none = dir.path().join("none");
        assert!(matches!(
            resolve("latest", &none),
            Err(CheckpointError::Missing(_))
        ));
    }
}
