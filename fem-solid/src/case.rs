//! `[solid.fem]`: the finite-element solid's own section of the shared `[solid]` table (a solver section,
//! see `solid_core::case`), read and checked by `fem-solid` alone.

use serde::{Deserialize, Serialize};

/// `[solid.fem]`: mesh, element, constitutive law and time integration of `fem-solid` (defaults in
/// [`crate::setup::filled`], documented in `cases/README.md`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FemSection {
    /// Element order: 1 (Q4 in 2D, hex8 in 3D) or 2 (Q9, hex27; default).
    pub order: Option<u32>,
    /// A Gmsh mesh of the body (MSH 4.1, ASCII or binary: quadrangles in 2D, hexahedra in 3D, first or
    /// second order), relative to the case file; without it the solver meshes the blocks, which must
    /// then be plain boxes. `order` and `element_size` come from the file.
    pub mesh: Option<String>,
    /// Names of the mesh's physical groups whose nodes are clamped (held fixed), besides the nodes inside
    /// `solid.clamps` boxes.
    pub clamp_groups: Option<Vec<String>>,
    /// Target element size, m (default: the thinnest block side / 2, so two quadratic elements through a
    /// plate's thickness); each block side is split into `round(side / element_size)` equal elements.
    pub element_size: Option<f64>,
    /// Constitutive law (default `"corotated"`, the SPH solid's).
    pub law: Option<FemLaw>,
    /// Time step of a standalone run, s (default: the smaller of `probe_interval` and `output_interval`;
    /// both must be whole multiples of it). A coupled run takes one step per window (or `coupling.substeps`).
    pub time_step: Option<f64>,
    /// Newmark `beta` (default 0.25, average acceleration).
    pub newmark_beta: Option<f64>,
    /// Newmark `gamma` (default 0.5).
    pub newmark_gamma: Option<f64>,
    /// Newton stops when the largest displacement correction is below this fraction of the smallest
    /// element side (default 1e-8: far below the f32 resolution of the positions a coupled run sends).
    pub newton_tolerance: Option<f64>,
    /// Most Newton iterations per step before the step fails (default 25).
    pub max_newton_iterations: Option<u32>,
    /// Spacing of the interface points a coupled run exchanges, m (default: the coupled case's `fluid.dx`,
    /// else `solid.dx`).
    pub interface_spacing: Option<f64>,
}

/// Constitutive laws of the finite-element solid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FemLaw {
    /// Corotated linear elasticity, `P = R (lambda tr(S - I) I + 2 mu (S - I))`, `F = R S` (polar): the
    /// SPH solid's law.
    Corotated,
    /// Saint Venant-Kirchhoff, `S = lambda tr(E) I + 2 mu E`, `E = (F^T F - I)/2`, `P = F S`.
    SaintVenantKirchhoff,
}
