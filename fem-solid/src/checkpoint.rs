//! Checkpoints of the finite-element solid (`DIR/checkpoints/solid_<step>.ckpt` standalone,
//! `solid_w<window>.ckpt` in a coupled run) in the framing every solid shares
//! (`solid_core::checkpoint`: participant `fem-solid`, case hash with `[solid.fem]`, the mesh's
//! geometry hash of node positions and clamped flags, loop state, window), and restart from them,
//! bit-identical to the run that was not interrupted.
//!
//! Sections (`f64`, `node * dim + d`): `fem.u`, `fem.v`, `fem.a`, `fem.point` (the point forces of the
//! last window), and `fem.lu_u`: the displacements at which the factorization the next step starts from
//! was made (empty if none): modified Newton reuses that factorization, so a restart refactorizes there
//! to take the very same iterations.

use std::path::{Path, PathBuf};

use anyhow::bail;
use serde::{Deserialize, Serialize};
use solid_core::checkpoint::{self as frame, section_f64, Identity, LoopState};
use spillway_infra::io::checkpoint::f64_bytes;

use crate::mesh::Mesh;
use crate::solver::{FemSolid, FemState};

pub use solid_core::checkpoint::resolve;

/// The participant's name in the header.
pub const PARTICIPANT: &str = "fem-solid";

/// The finite-element solid's own header fields.
#[derive(Serialize, Deserialize)]
struct FemHeader {
    dofs: usize,
    lu_shift_bits: Option<u64>,
    newton_total: u64,
    newton_max: u32,
    factorizations: u64,
}

/// Hash of the mesh: node positions' bits and clamped flags.
pub fn mesh_hash(mesh: &Mesh) -> String {
    solid_core::checkpoint::geometry_hash(&mesh.nodes, &mesh.fixed)
}

/// Writes `solid`'s checkpoint into `dir/checkpoints/` (of window boundary `window` in a coupled run)
/// and prunes old ones of the same kind.
pub fn write(
    dir: &Path,
    id: &Identity<'_>,
    window: Option<u64>,
    state: &LoopState,
    solid: &FemSolid,
) -> anyhow::Result<PathBuf> {
    let (lu_u, shift) = solid.factorization_point();
    let header = FemHeader {
        dofs: solid.state().u.len(),
        lu_shift_bits: shift.map(f64::to_bits),
        newton_total: solid.newton_total,
        newton_max: solid.newton_max,
        factorizations: solid.factorizations,
    };
    let s = solid.state();
    frame::write(
        dir,
        id,
        window,
        state,
        &header,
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
}

/// Reads `path` into `solid` (built from the same case) and returns the loop state and window;
/// refused when the file is not fem-solid's, or of another case's physics or mesh.
pub fn read(
    path: &Path,
    id: &Identity<'_>,
    solid: &mut FemSolid,
) -> anyhow::Result<(LoopState, Option<u64>)> {
    let dofs = solid.state().u.len();
    let r = frame::read::<FemHeader, _>(path, id, |h| {
        if h.dofs != dofs {
            bail!("holds {} degrees of freedom; this mesh has {dofs}", h.dofs);
        }
        Ok(())
    })?;
    let sec = |n: &str| section_f64(&r, path, n);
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
    if let Some(bits) = r.solver.lu_shift_bits {
        solid.refactorize_at(&lu_u, f64::from_bits(bits))?;
    }
    solid.newton_total = r.solver.newton_total;
    solid.newton_max = r.solver.newton_max;
    solid.factorizations = r.solver.factorizations;
    Ok((r.state, r.window))
}
