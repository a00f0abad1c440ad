//! Checkpoints of the finite-element solid (`DIR/checkpoints/solid_<step>.ckpt` standalone,
//! `solid_w<window>.ckpt` in a coupled run), in `sph_core`'s checksummed container, and restart from
//! them, bit-identical to the run that was not interrupted.
//!
//! Sections (`f64`, `node * dim + d`): `fem.u`, `fem.v`, `fem.a`, `fem.point` (the point forces of the
//! last window), and `fem.lu_u`: the displacements at which the factorization the next step starts from
//! was made (empty if none): modified Newton reuses that factorization, so a restart refactorizes there
//! to take the very same iterations. The header holds the loop state, the case hash (the physics: the
//! SPH solid's definition, `[solid.fem]` included) and a hash of the mesh (node positions, clamped flags).

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context};
use serde::{Deserialize, Serialize};
use sph_core::io::checkpoint::{self, f64_bytes, fnv1a, to_f64, Checkpoint};

use crate::mesh::Mesh;
use crate::solver::{FemSolid, FemState};

/// File name prefix (the solid's, so the coupler's restart search finds it).
pub const PREFIX: &str = "solid";
/// Checkpoints kept.
pub const KEEP: usize = 3;

/// The loop's state.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct LoopState {
    /// Simulated time, s.
    pub t: f64,
    /// Steps taken.
    pub steps: u64,
    /// Newton iterations so far, and the most in a step.
    pub newton_total: u64,
    /// Most Newton iterations in one step.
    pub newton_max: u32,
    /// Factorizations so far.
    pub factorizations: u64,
    /// Time of the last mesh output.
    pub last_output: Option<f64>,
}

#[derive(Serialize, Deserialize)]
struct Header {
    participant: String,
    case_hash: String,
    mesh_hash: String,
    dofs: usize,
    lu_shift_bits: Option<u64>,
    state: LoopState,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    window: Option<u64>,
}

/// Hash of the mesh: node positions' bits and clamped flags.
pub fn mesh_hash(mesh: &Mesh) -> String {
    let mut bytes = f64_bytes(mesh.nodes.iter().flat_map(|x| [x[0], x[1], x[2]]));
    bytes.extend(mesh.fixed.iter().map(|c| *c as u8));
    format!("{:016x}", fnv1a(&bytes))
}

/// Writes `solid`'s checkpoint as `dir/checkpoints/<name>` and prunes old ones of the same kind.
pub fn write(
    dir: &Path,
    name: &str,
    window: Option<u64>,
    case_hash: &str,
    solid: &FemSolid,
    state: &LoopState,
) -> anyhow::Result<PathBuf> {
    let cdir = dir.join("checkpoints");
    std::fs::create_dir_all(&cdir).with_context(|| format!("creating {}", cdir.display()))?;
    let (lu_u, shift) = solid.factorization_point();
    let header = Header {
        participant: "fem-solid".into(),
        case_hash: case_hash.into(),
        mesh_hash: mesh_hash(solid.mesh()),
        dofs: solid.state().u.len(),
        lu_shift_bits: shift.map(f64::to_bits),
        state: state.clone(),
        window,
    };
    let s = solid.state();
    let path = cdir.join(name);
    checkpoint::write(
        &path,
        &serde_json::to_string(&header)?,
        &[
            ("fem.u", f64_bytes(s.u.iter().copied())),
            ("fem.v", f64_bytes(s.v.iter().copied())),
            ("fem.a", f64_bytes(s.a.iter().copied())),
            ("fem.point", f64_bytes(solid.point_forces().iter().copied())),
            (
                "fem.lu_u",
                f64_bytes(lu_u.unwrap_or_default().iter().copied()),
            ),
        ],
    )
    .with_context(|| format!("writing {}", path.display()))?;
    let kind = if window.is_some() {
        format!("{PREFIX}_w")
    } else {
        PREFIX.to_string()
    };
    // standalone names are `solid_<step>`, coupled `solid_w<window>`: prune each kind apart
    let all: Vec<PathBuf> = checkpoint::list(&cdir, PREFIX)
        .into_iter()
        .filter(|p| {
            let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            n.starts_with(kind.as_str())
                && (window.is_some() || !n.starts_with(&format!("{PREFIX}_w")))
        })
        .collect();
    if all.len() > KEEP {
        for p in &all[..all.len() - KEEP] {
            let _ = std::fs::remove_file(p);
        }
    }
    Ok(path)
}

/// The checkpoint `--restart ARG` names (`latest`, a folder or a file).
pub fn resolve(arg: &str, out: &Path) -> anyhow::Result<PathBuf> {
    Ok(checkpoint::resolve(arg, out, PREFIX)?)
}

/// Reads `path` into `solid` (built from the same case) and returns the loop state and window;
/// refused when the file is not fem-solid's, or of another case's physics or mesh.
pub fn read(
    path: &Path,
    case_hash: &str,
    solid: &mut FemSolid,
) -> anyhow::Result<(LoopState, Option<u64>)> {
    let c = Checkpoint::read(path).map_err(|e| anyhow!("checkpoint {}: {e}", path.display()))?;
    let h: Header = serde_json::from_str(&c.header)
        .map_err(|e| anyhow!("checkpoint {}: unreadable header: {e}", path.display()))?;
    if h.participant != "fem-solid" {
        bail!(
            "checkpoint {} was written by {}, not fem-solid",
            path.display(),
            h.participant
        );
    }
    if h.case_hash != case_hash {
        bail!(
            "checkpoint {} is of a case with other physics (case hash {} here, {} in the checkpoint)",
            path.display(),
            case_hash,
            h.case_hash
        );
    }
    if h.mesh_hash != mesh_hash(solid.mesh()) || h.dofs != solid.state().u.len() {
        bail!("checkpoint {} is of another mesh", path.display());
    }
    let sec = |n: &str| -> anyhow::Result<Vec<f64>> {
        Ok(to_f64(c.section(n).map_err(|e| {
            anyhow!("checkpoint {}: {e}", path.display())
        })?))
    };
    solid.set_state(FemState {
        u: sec("fem.u")?,
        v: sec("fem.v")?,
        a: sec("fem.a")?,
    })?;
    let fp = sec("fem.point")?;
    if fp.len() != solid.point_forces().len() {
        bail!(
            "checkpoint {} is corrupt: point forces of the wrong length",
            path.display()
        );
    }
    solid.point_forces_mut().copy_from_slice(&fp);
    let lu_u = sec("fem.lu_u")?;
    if let Some(bits) = h.lu_shift_bits {
        solid.refactorize_at(&lu_u, f64::from_bits(bits))?;
    }
    solid.newton_total = h.state.newton_total;
    solid.newton_max = h.state.newton_max;
    solid.factorizations = h.state.factorizations;
    Ok((h.state, h.window))
}
