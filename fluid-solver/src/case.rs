//! The fluid case file: schema, defaults and checks. Every key is documented in `cases/README.md`.

use serde::{Deserialize, Serialize};

pub use crate::backend::BackendKind;
use sph_core::kernel::KernelKind;
use spillway_infra::io::reference::ReferenceSpec;

spillway_infra::case_schema! {
    /// A fluid case (`fluid-solver run CASE`); the coupled case adds `[solid]` and `[coupling]`.
    pub struct FluidCase {
        /// The fluid.
        pub fluid: FluidSection,
    }
}

/// `[fluid]`: material, resolution, geometry, numerics and probes.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSection {
    /// Initial particle spacing, m.
    pub dx: f64,
    /// Rest density `rho0`, kg/m^3 (default 1000).
    pub density: Option<f64>,
    /// Kinematic viscosity `nu`, m^2/s (default 1e-6, water).
    pub viscosity: Option<f64>,
    /// Artificial sound speed `c0`, m/s (default `10 sqrt(2 |g| H)`, `H` the fluid's initial height).
    pub sound_speed: Option<f64>,
    /// Tait exponent (default 7).
    pub gamma: Option<f64>,
    /// `h = h_factor dx` (default 1.3 in 2D, 1.2 in 3D).
    pub h_factor: Option<f64>,
    /// Kernel (default `"wendland-c2"`).
    pub kernel: Option<KernelKind>,
    /// Box the neighbour grid covers (default: every particle's initial box grown by 10%); particles
    /// that leave it still interact, in its edge cells.
    pub domain: Option<BoxSpec>,
    /// Numerical options.
    pub numerics: Option<Numerics>,
    /// Coupled runs: the box the structure particles' cell list covers (default: `domain`). The
    /// structure must stay inside it (checked at every window); a box just around where the structure
    /// moves makes its per-step cell list and wall sums cheaper.
    pub structure_region: Option<BoxSpec>,
    /// Compute backend (default `"cpu"`; `"gpu"`: wgpu, standalone and coupled); `--backend`
    /// overrides it.
    pub backend: Option<BackendKind>,
    /// Shapes filled with fluid particles at rest (`cases/README.md`, "Shapes").
    pub blocks: Vec<ShapeSpec>,
    /// Walls: fixed, or moving with their `group`'s motion.
    pub walls: Option<Vec<WallSpec>>,
    /// Prescribed motions of wall groups (`cases/README.md`, "Moving walls"), one per group.
    pub motion: Option<Vec<MotionSpec>>,
    /// Named probes, sampled every `probe_interval` into `probes.csv`.
    pub probes: Option<Vec<ProbeSpec>>,
}

pub use spillway_geometry::{MotionSpec, ShapeSpec};
pub use spillway_infra::case::BoxSpec;

/// `[fluid.numerics]`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Density method (default `"summation-corrected"`).
    pub density: Option<DensityMethod>,
    /// Wall pressure (default `"eos"`).
    pub wall_pressure: Option<WallPressure>,
    /// Pressure of structure (moving wall) particles in a coupled run (default `"adami"`; `"paper"`:
    /// summation density and the EOS, as the SOPHIA-FSI paper).
    pub structure_pressure: Option<StructurePressure>,
    /// Wall velocity in the viscous terms (default `"free-slip"`).
    pub wall_velocity: Option<WallVelocity>,
    /// The pressure gradient (default `"standard"`; `"corrected"`: kernel-gradient corrected, see
    /// `physics::correction`).
    pub pressure_gradient: Option<PressureGradient>,
    /// Particle shifting (default `"none"`; `"delta-plus"`: Sun et al. 2017, both backends).
    pub shifting: Option<Shifting>,
    /// The shifting law's coefficient `A` in `dr = -A h u_max dt sum(...)` (default 4: Sun et al.'s
    /// `CFL Ma (2h)^2` per time step `CFL h / c0`).
    pub shifting_coefficient: Option<f64>,
    /// The pairs' acoustic dissipation (default `"none"`: Monaghan's artificial viscosity alone;
    /// `"low-dissipation"`: Zhang, Hu & Adams 2017's Riemann solver with its limiter, see
    /// `physics::riemann`).
    pub riemann: Option<Riemann>,
    /// Monaghan artificial viscosity `alpha` (default 0.02; with `riemann = "low-dissipation"` it acts
    /// on wall and structure pairs only).
    pub artificial_viscosity: Option<f64>,
    /// delta-SPH coefficient for `density = "continuity"` (default 0.1).
    pub delta: Option<f64>,
    /// Coefficient of the acoustic and force time-step limits (default 0.25).
    pub cfl: Option<f64>,
    /// Reorder particles by cell every this many steps (default 20).
    pub reorder_every: Option<u32>,
    /// Gravity ramp time, s (default 0: full gravity from the start). Gravity grows as
    /// `g (1 + sin(pi (t/T - 1/2)))/2` over `[0, T]` (Adami, Hu & Adams 2012, hydrostatic test), so a
    /// fluid released at rest settles without ringing acoustically.
    pub gravity_ramp: Option<f64>,
    /// A fixed time step, s, instead of the adaptive one (default: adaptive). For reproducing another
    /// run step for step; the run stops with an error if it exceeds the stable step.
    pub time_step: Option<f64>,
}

/// How fluid density is obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DensityMethod {
    /// Summation, free-surface particles re-initialised to `max(rho, rho0)` (default).
    SummationCorrected,
    /// Continuity equation with delta-SPH diffusion.
    Continuity,
    /// Plain summation (the SOPHIA-FSI paper).
    Summation,
}

/// How wall particles get their pressure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallPressure {
    /// Density by summation (continuity with `density = "continuity"`), pressure by the EOS (default).
    Eos,
    /// Extrapolated from the fluid (Adami et al. 2012).
    Adami,
}

/// How structure particles (the solid's surface, in a coupled run) get their pressure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StructurePressure {
    /// Extrapolated from the fluid with the structure's acceleration (Adami et al. 2012) (default).
    Adami,
    /// Summation density and the EOS, as the fixed walls' `eos` (the SOPHIA-FSI paper).
    Paper,
}

/// The SPH form of the pressure gradient.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PressureGradient {
    /// `-sum_j m (p_i + p_j)/(rho_i rho_j) gradW_ij` (default): 0.964 of the exact gradient on the
    /// lattice at `h = 1.3 dx`.
    Standard,
    /// `-sum_j m (p_i B_j + p_j B_i)/(rho_i rho_j) gradW_ij`, `B` the inverse of the kernel's
    /// first-moment matrix: exact for a linear pressure, momentum still conserved.
    Corrected,
}

/// Particle shifting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shifting {
    /// None (default).
    None,
    /// The delta-plus SPH shifting law with its free-surface treatment (`cpu::shifting`).
    DeltaPlus,
}

/// The Riemann solver of the pressure term.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Riemann {
    /// None (default): the central pressure `p_i + p_j`, dissipation by the artificial viscosity.
    None,
    /// Between fluid particles, the linearised (acoustic) Riemann solver's interface pressure with the
    /// low-dissipation limiter of Zhang, Hu & Adams 2017, `p_i + p_j + rho0 du min(3 du, c0)` (`du`
    /// the pair's approach speed), in place of the artificial viscosity; wall pairs keep the latter.
    LowDissipation,
}

/// Which wall velocity the viscous terms see.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallVelocity {
    /// The wall's own velocity (default).
    FreeSlip,
    /// `2 v_w - v~_w` (Adami et al. 2012).
    NoSlip,
}

spillway_geometry::shape_schema! {
    /// A fixed wall: a shape filled with wall particles, or wall layers outside a shape's surface (a
    /// container: the fluid inside).
    pub struct WallSpec {
        /// `"container"` (default): layers outside the shape's surface; `"solid"`: the shape filled
        /// with wall particles (an obstacle).
        pub kind: Option<WallKind>,
        /// Layers of a container (default `ceil(2 h / dx)`, the kernel support).
        pub layers: Option<u32>,
        /// Faces of a box container left open (default `["+y"]` in 2D, `["+z"]` in 3D); another
        /// shape's container is opened by `subtract`ing a shape from it.
        pub open: Option<Vec<Face>>,
        /// The group whose `[[fluid.motion]]` moves this wall (default: none, the wall is fixed).
        pub group: Option<String>,
    }
}

/// Kind of wall block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallKind {
    /// A box open on some faces, walls outside it.
    Container,
    /// A filled box.
    Solid,
}

/// A box face.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Face {
    /// Low x.
    #[serde(rename = "-x")]
    MinusX,
    /// High x.
    #[serde(rename = "+x")]
    PlusX,
    /// Low y.
    #[serde(rename = "-y")]
    MinusY,
    /// High y.
    #[serde(rename = "+y")]
    PlusY,
    /// Low z.
    #[serde(rename = "-z")]
    MinusZ,
    /// High z.
    #[serde(rename = "+z")]
    PlusZ,
}

impl Face {
    /// Axis and side (false = low) of the face.
    pub fn axis_side(self) -> (usize, bool) {
        match self {
            Face::MinusX => (0, false),
            Face::PlusX => (0, true),
            Face::MinusY => (1, false),
            Face::PlusY => (1, true),
            Face::MinusZ => (2, false),
            Face::PlusZ => (2, true),
        }
    }
}

/// A named probe.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// Column name in `probes.csv`.
    pub name: String,
    /// What it measures.
    pub kind: ProbeKind,
    /// `front`: axis along which the front is measured; `wall-force`: the force component (default `"x"`).
    pub axis: Option<Axis>,
    /// `front`: a particle counts if it has at least this many fluid neighbours (default 1), which
    /// ignores isolated spray.
    pub min_neighbours: Option<u32>,
    /// `pressure`: the point, m; `elevation`: a point of its vertical line (the last component is
    /// ignored), m.
    pub point: Option<Vec<f64>>,
    /// `wall-force`: the box whose wall particles are summed, m.
    pub region: Option<BoxSpec>,
    /// `wall-force`: the moving group whose wall particles are summed (instead of `region`);
    /// `pressure`, `elevation`: the moving group the point moves with (given at t = 0).
    pub group: Option<String>,
    /// Reference data to compare with and plot.
    pub references: Option<Vec<ReferenceSpec>>,
}

/// Probe kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProbeKind {
    /// Surge front: the largest coordinate along `axis` of a fluid particle with fluid neighbours, plus
    /// `dx/2` (the particle's own extent), m.
    Front,
    /// Pressure at `point`, Shepard-interpolated from the fluid particles within the kernel support, Pa.
    Pressure,
    /// Force of the fluid on the wall particles inside `region`, component `axis`: N in 3D, N per metre
    /// of depth in 2D. The exact opposite of the wall terms in the fluid's momentum equation, so the
    /// sum over all walls balances the fluid's weight at rest.
    WallForce,
    /// Free-surface height on the vertical line through `point` (its last, vertical component is
    /// ignored): the highest point of the line where the kernel-smoothed fluid fraction
    /// `sum_j (m_j / rho_j) W(x - x_j)` reaches 1/2, m; NaN where the line is dry.
    Elevation,
}

/// A coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// x
    X,
    /// y
    Y,
    /// z
    Z,
}

impl Axis {
    /// Component index.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// Defaults, in one place (also quoted by `cases/README.md`).
pub mod defaults {
    /// kg/m^3
    pub const DENSITY: f64 = 1000.0;
    /// m^2/s
    pub const VISCOSITY: f64 = 1.0e-6;
    /// Tait exponent.
    pub const GAMMA: f64 = 7.0;
    /// `h / dx` in 2D.
    pub const H_FACTOR_2D: f64 = 1.3;
    /// `h / dx` in 3D.
    pub const H_FACTOR_3D: f64 = 1.2;
    /// Monaghan alpha.
    pub const ALPHA: f64 = 0.02;
    /// delta-SPH.
    pub const DELTA: f64 = 0.1;
    /// The shifting law's `A` (Sun et al. 2017: `CFL Ma (2h)^2` per step `CFL h / c0` = `4 h u dt`).
    pub const SHIFTING: f64 = 4.0;
    /// Time-step coefficient.
    pub const CFL: f64 = 0.25;
    /// Steps between reorders.
    pub const REORDER_EVERY: u32 = 20;
    /// m/s^2
    pub const G: f64 = spillway_infra::case::header::G;
}

impl FluidCase {
    /// Fills every optional key that has a fixed default (the sound speed and layer counts, which
    /// depend on the geometry, are resolved in [`crate::setup`]).
    pub fn fill_defaults(&mut self) {
        let dim = self.dimension as usize;
        self.fill_header_defaults();
        let f = &mut self.fluid;
        f.density.get_or_insert(defaults::DENSITY);
        f.viscosity.get_or_insert(defaults::VISCOSITY);
        f.gamma.get_or_insert(defaults::GAMMA);
        f.h_factor.get_or_insert(if dim == 3 {
            defaults::H_FACTOR_3D
        } else {
            defaults::H_FACTOR_2D
        });
        f.kernel.get_or_insert(KernelKind::WendlandC2);
        f.backend.get_or_insert(BackendKind::Cpu);
        let n = f.numerics.get_or_insert_with(Numerics::default);
        n.density.get_or_insert(DensityMethod::SummationCorrected);
        n.wall_pressure.get_or_insert(WallPressure::Eos);
        n.wall_velocity.get_or_insert(WallVelocity::FreeSlip);
        n.pressure_gradient
            .get_or_insert(PressureGradient::Standard);
        n.structure_pressure.get_or_insert(StructurePressure::Adami);
        n.shifting.get_or_insert(Shifting::None);
        n.shifting_coefficient.get_or_insert(defaults::SHIFTING);
        n.riemann.get_or_insert(Riemann::None);
        n.artificial_viscosity.get_or_insert(defaults::ALPHA);
        n.delta.get_or_insert(defaults::DELTA);
        n.cfl.get_or_insert(defaults::CFL);
        n.reorder_every.get_or_insert(defaults::REORDER_EVERY);
        n.gravity_ramp.get_or_insert(0.0);
        for w in f.walls.get_or_insert_with(Vec::new) {
            w.kind.get_or_insert(WallKind::Container);
            let a_box = matches!(w.shape, None | Some(spillway_geometry::ShapeKind::Box))
                && w.subtract.as_ref().is_none_or(|s| s.is_empty());
            if w.kind == Some(WallKind::Container) && a_box {
                w.open
                    .get_or_insert_with(|| vec![if dim == 3 { Face::PlusZ } else { Face::PlusY }]);
            }
        }
        for p in f.probes.get_or_insert_with(Vec::new) {
            if p.kind == ProbeKind::Front {
                p.axis.get_or_insert(Axis::X);
                p.min_neighbours.get_or_insert(1);
            }
            if p.kind == ProbeKind::WallForce {
                p.axis.get_or_insert(Axis::X);
            }
        }
    }

    /// The numerics, defaults filled.
    pub fn numerics(&self) -> &Numerics {
        self.fluid.numerics.as_ref().expect("defaults filled")
    }
}
