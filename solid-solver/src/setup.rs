//! From a case file to a ready SPH solid: the shared checks and lattice of `solid_core::setup` (the
//! blocks' lattice at `solid.dx` is the particles), then the SPH solid's own parameters.

use std::ops::Deref;
use std::path::Path;

use solid_core::case::SolidProbeKind;
use solid_core::setup::{AnyDim, NoChecks, ResolvedProbe, SolidBase, SolverInfo};
use sph_core::kernel::Kernel;
use sph_core::Real;
use spillway_infra::case::CaseError;

use crate::solver::{Solid, SolidParams};

pub use solid_core::setup::OTHER_SECTIONS;

/// Host memory per solid particle, bytes, with its reference neighbour list and corrected gradients:
/// measured peak RSS per particle (`docs/benchmarks.md`, "Memory": 1,980 in 2D, the oscillating plate,
/// about 20 pairs per particle; 5,150 in 3D, a clamped plate, about 50 pairs), rounded up.
const BYTES_PER_PARTICLE: [f64; 2] = [2000.0, 6000.0];

/// The SPH solid, as the shared checks see it.
pub const SOLVER: SolverInfo = SolverInfo {
    name: "solid-solver",
    section: None,
    bytes_per_site: BYTES_PER_PARTICLE,
    lattice_is_body: true,
};

/// The value of probe `p` for `solid`'s current state.
pub fn sample<const D: usize>(p: &ResolvedProbe, solid: &Solid<D>) -> f64 {
    let i = p.particle;
    match p.kind {
        SolidProbeKind::Displacement => {
            solid.positions()[i][p.component] - solid.reference_positions()[i][p.component]
        }
        SolidProbeKind::Velocity => solid.velocities()[i][p.component],
    }
}

/// A checked case with its particles, for dimension `D`: the shared `[solid]` (the lattice is the
/// particles) and the SPH parameters.
#[derive(Debug)]
pub struct Setup<const D: usize> {
    /// The checked `[solid]`.
    pub base: SolidBase<D>,
    /// Resolved parameters.
    pub params: SolidParams,
}

impl<const D: usize> Deref for Setup<D> {
    type Target = SolidBase<D>;
    fn deref(&self) -> &SolidBase<D> {
        &self.base
    }
}

impl<const D: usize> Setup<D> {
    /// Builds the solver for this setup.
    pub fn solid(&self) -> Solid<D> {
        Solid::new(
            self.params.clone(),
            self.x0.clone(),
            self.vel.clone(),
            self.clamped.clone(),
        )
    }

    fn new(base: SolidBase<D>) -> Self {
        let s = &base.case.solid;
        let dx = s.dx;
        let material = base.material;
        // Parameters.
        let h = s.h_factor.unwrap() * dx;
        let kernel = Kernel::new(s.kernel.unwrap(), h as Real, D);
        let n = s.numerics();
        let params = SolidParams {
            dx,
            kernel,
            material,
            alpha: n.artificial_viscosity.unwrap(),
            cfl: n.cfl.unwrap(),
            max_iter: n.max_iter.unwrap(),
            damping: n.damping.unwrap(),
            hourglass: n.hourglass.unwrap(),
            kernel_correction: n.kernel_correction.unwrap(),
            gravity: base.gravity,
        };

        Self { base, params }
    }
}

/// A setup of either dimension.
pub type AnySetup = AnyDim<Setup<2>, Setup<3>>;

/// Loads and checks `path` with `overrides`, and builds the particles.
pub fn prepare(path: &Path, overrides: &[String]) -> Result<AnySetup, CaseError> {
    prepare_ignoring(path, overrides, &[])
}

/// As [`prepare`], ignoring the top-level keys in `ignore` (see [`OTHER_SECTIONS`]).
pub fn prepare_ignoring(
    path: &Path,
    overrides: &[String],
    ignore: &[&str],
) -> Result<AnySetup, CaseError> {
    Ok(
        match solid_core::setup::prepare(path, overrides, ignore, &SOLVER, &mut NoChecks)? {
            AnyDim::D2(b) => AnyDim::D2(Setup::new(b)),
            AnyDim::D3(b) => AnyDim::D3(Setup::new(b)),
        },
    )
}
