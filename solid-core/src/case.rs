//! The solid case file: schema and defaults, shared by every elastic solid solver. The top level is
//! shared with the fluid (`name`, `dimension`, `end_time`, `output_interval`, `probe_interval`,
//! `gravity`); the solid's own keys live in `[solid]`, which the coupled case reuses as is
//! ([`SolidSection`]).
//!
//! **Solver sections.** A sub-table of `[solid]` may belong to one solver only (`[solid.fem]`, the
//! finite-element solid's mesh, element and time integration). The shared schema does not declare
//! their keys: it knows only their names ([`SOLVER_SECTIONS`]), removes them before reading `[solid]`,
//! and the solver that owns one reads it itself (`spillway_infra::case::section`), its errors located and
//! reported with the others. A solver that owns none leaves the others' alone.

use serde::{Deserialize, Serialize};
use sph_core::kernel::KernelKind;
use spillway_infra::io::reference::ReferenceSpec;

spillway_infra::case_schema! {
    /// A solid case (`solid-solver run CASE`, `fem-solid run CASE`).
    pub struct SolidCase {
        /// The solid.
        pub solid: SolidSection,
    }
}

/// Sub-tables of `[solid]` that belong to one solver: (key under `[solid]`, the solver that reads it). A
/// new solid solver with keys of its own adds its section here; the others leave it alone.
pub const SOLVER_SECTIONS: &[(&str, &str)] = &[("fem", "fem-solid")];

/// A 2D solid's out-of-plane model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlaneModel {
    /// Plane strain: no strain across the plane (a body long in z).
    Strain,
    /// Plane stress: no stress across the plane (a thin sheet).
    Stress,
}

/// `[solid]`: material, resolution, geometry, numerics and probes.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidSection {
    /// Initial particle spacing, m.
    pub dx: f64,
    /// Density `rho_s`, kg/m^3.
    pub density: f64,
    /// Young's modulus `E`, Pa (with `poisson_ratio`; or give `bulk_modulus` and `shear_modulus`).
    pub youngs_modulus: Option<f64>,
    /// Poisson's ratio `nu`, in (-1, 0.5).
    pub poisson_ratio: Option<f64>,
    /// Bulk modulus `K`, Pa (with `shear_modulus`).
    pub bulk_modulus: Option<f64>,
    /// Shear modulus `G`, Pa (with `bulk_modulus`).
    pub shear_modulus: Option<f64>,
    /// 2D only: the out-of-plane model, `"strain"` (default: a body long across the plane, no
    /// out-of-plane strain) or `"stress"` (a thin body, no out-of-plane stress: `lambda` becomes
    /// `2 lambda G / (lambda + 2 G)`).
    pub plane: Option<PlaneModel>,
    /// `h = h_factor dx` (default 1.3 in 2D, 1.2 in 3D).
    pub h_factor: Option<f64>,
    /// Kernel (default `"wendland-c2"`).
    pub kernel: Option<KernelKind>,
    /// Shapes filled with solid particles (must not overlap; `cases/README.md`, "Shapes"). The
    /// finite-element solid meshes boxes itself and reads any other shape's mesh from `[solid.fem]`.
    pub blocks: Vec<ShapeSpec>,
    /// Boxes whose particles are clamped (held fixed; they still act as neighbours).
    pub clamps: Option<Vec<BoxSpec>>,
    /// Initial velocity (default: at rest).
    pub initial_velocity: Option<InitialVelocity>,
    /// Numerical options.
    pub numerics: Option<SolidNumerics>,
    /// Named probes, sampled every `probe_interval` into `probes.csv`.
    pub probes: Option<Vec<SolidProbe>>,
}

pub use spillway_geometry::ShapeSpec;
pub use spillway_infra::case::BoxSpec;

/// `[solid.numerics]`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidNumerics {
    /// Kernel gradient correction `L_i` (Peer et al. 2018), default true; the SOPHIA-FSI paper ran without.
    pub kernel_correction: Option<bool>,
    /// Monaghan artificial viscosity `alpha_s` (default 0.1), with the solid's sound speed.
    pub artificial_viscosity: Option<f64>,
    /// Time-step coefficient: `dt = cfl h / (c_s + u_max)` (default 0.3).
    pub cfl: Option<f64>,
    /// Most rotation-extraction iterations per particle and step (default 20).
    pub max_iter: Option<u32>,
    /// Mass-proportional damping coefficient `c`, 1/s: `dv/dt -= c v` (default 0). For quasi-static cases
    /// (dynamic relaxation); it does not change the static solution.
    pub damping: Option<f64>,
    /// Hourglass control coefficient `alpha_hg` (Ganzenmueller 2015), default 0 (off): a pair force
    /// against the part of each pair's displacement the particles' deformation gradients do not
    /// predict, which zero-energy modes leave unresisted.
    pub hourglass: Option<f64>,
}

/// `[solid.initial_velocity]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialVelocity {
    /// The velocity field.
    pub kind: InitialVelocityKind,
    /// `uniform`: the velocity, m/s.
    pub value: Option<Vec<f64>>,
    /// `cantilever-mode`: x of the clamp (where the mode shape starts), m.
    pub clamp_x: Option<f64>,
    /// `cantilever-mode`: free length `L` beyond the clamp, m.
    pub length: Option<f64>,
    /// `cantilever-mode`: `V_f` in `v_y = V_f c0 f(x)/f(L)`, `c0 = sqrt(K/rho)`.
    pub v_f: Option<f64>,
    /// `cantilever-mode`: `k L` of the mode (default 1.875, the first).
    pub k_l: Option<f64>,
}

/// Initial velocity fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitialVelocityKind {
    /// The same velocity everywhere (clamped particles stay at rest).
    Uniform,
    /// Transverse velocity (along y) with the cantilever mode shape of Gray, Monaghan & Swift 2001:
    /// `v_y(x) = V_f c0 f(x - clamp_x)/f(L)`, zero for `x <= clamp_x`.
    CantileverMode,
}

/// A named probe.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidProbe {
    /// Column name in `probes.csv`.
    pub name: String,
    /// What it measures.
    pub kind: SolidProbeKind,
    /// The particle nearest to this reference point (ties: the lowest index), m.
    pub point: Vec<f64>,
    /// Component (`"x"`, `"y"`, `"z"`).
    pub component: Component,
    /// Analytic reference to compare with (also plotted).
    pub analytic: Option<Analytic>,
    /// Published statistics of a periodic response to compare with (frequency, mean and amplitude, with
    /// their source), for benchmarks that give no time series (Turek & Hron's CSM3).
    pub periodic: Option<PeriodicReference>,
    /// Reference data files to compare with and plot.
    pub references: Option<Vec<ReferenceSpec>>,
}

/// Probe kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolidProbeKind {
    /// Displacement `x - X` of one particle, m.
    Displacement,
    /// Velocity of one particle, m/s.
    Velocity,
}

/// A coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Component {
    /// x
    X,
    /// y
    Y,
    /// z
    Z,
}

impl Component {
    /// Component index.
    pub fn index(self) -> usize {
        match self {
            Component::X => 0,
            Component::Y => 1,
            Component::Z => 2,
        }
    }
}

/// `[solid.probes.analytic]`: an Euler-Bernoulli cantilever of free length `length` and thickness
/// `thickness` (plane strain, `E' = E/(1 - nu^2)`), material from `[solid]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Analytic {
    /// Which solution.
    pub kind: AnalyticKind,
    /// Free length `L`, m.
    pub length: f64,
    /// Thickness `H`, m.
    pub thickness: f64,
    /// x of the clamp, m (default 0).
    pub clamp_x: Option<f64>,
}

/// `[solid.probes.periodic]`: a periodic response as benchmarks publish it: `mean +- amplitude` at
/// `frequency`, with `mean = (max + min)/2` and `amplitude = (max - min)/2` of the probe over `t >= from`
/// (Turek & Hron 2006's definition) and the frequency from the up-crossings of the mean.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicReference {
    /// Published mean, SI.
    pub mean: f64,
    /// Published amplitude (half the range), SI.
    pub amplitude: f64,
    /// Published frequency, Hz (optional).
    pub frequency: Option<f64>,
    /// Start of the measured interval, s (default 0).
    pub from: Option<f64>,
    /// Where the numbers come from (cited in the summary).
    pub source: String,
}

/// Analytic solutions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AnalyticKind {
    /// First-mode free vibration from the initial velocity: `u(t) = (v0/omega) sin(omega t)`, `v0` the
    /// probe particle's initial velocity, `omega^2 = E' H^2 k^4 / (12 rho)`, `k = 1.875/L`. The summary
    /// reports the measured period and first amplitude against it.
    FreeVibration,
    /// Static deflection under the case's gravity, `w(x) = q x^2 (6 L^2 - 4 L x + x^2) / (24 E' I)`
    /// (`q = rho |g| H`, `I = H^3/12`, x from the clamp; `q L^4/(8 E' I)` at the tip), taken at the probe
    /// particle's reference x, with the sign of gravity. The summary compares the final value.
    CantileverGravity,
    /// Static deflection of a plate clamped at both ends (span `L` from `clamp_x`) under the case's
    /// gravity, `w(x) = q x^2 (L - x)^2 / (24 E' I)` (`q L^4 / (384 E' I)` at mid-span), at the probe
    /// particle's reference x, with the sign of gravity. The summary compares the final value.
    ClampedGravity,
}

/// Defaults, in one place.
pub mod defaults {
    /// `h / dx` in 2D.
    pub const H_FACTOR_2D: f64 = 1.3;
    /// `h / dx` in 3D.
    pub const H_FACTOR_3D: f64 = 1.2;
    /// Monaghan `alpha_s`.
    pub const ALPHA: f64 = 0.1;
    /// Time-step coefficient (docs/physics.md: `dt_s = cfl h/(c_s + u_max)`, cfl default 0.3).
    pub const CFL: f64 = 0.3;
    /// Rotation-extraction iterations.
    pub const MAX_ITER: u32 = 20;
    /// `k L` of the first cantilever mode.
    pub const K_L: f64 = 1.875;
    /// m/s^2
    pub const G: f64 = spillway_infra::case::header::G;
}

impl SolidCase {
    /// Fills every optional key that has a fixed default.
    pub fn fill_defaults(&mut self) {
        self.fill_header_defaults();
        self.solid.fill_defaults(self.dimension as usize);
    }
}

impl SolidSection {
    /// Fills every optional key of `[solid]` that has a fixed default (`dim` = 2 or 3).
    pub fn fill_defaults(&mut self, dim: usize) {
        self.h_factor.get_or_insert(if dim == 3 {
            defaults::H_FACTOR_3D
        } else {
            defaults::H_FACTOR_2D
        });
        self.kernel.get_or_insert(KernelKind::WendlandC2);
        if dim == 2 {
            self.plane.get_or_insert(PlaneModel::Strain);
        }
        self.clamps.get_or_insert_with(Vec::new);
        let n = self.numerics.get_or_insert_with(SolidNumerics::default);
        n.kernel_correction.get_or_insert(true);
        n.artificial_viscosity.get_or_insert(defaults::ALPHA);
        n.cfl.get_or_insert(defaults::CFL);
        n.max_iter.get_or_insert(defaults::MAX_ITER);
        n.damping.get_or_insert(0.0);
        n.hourglass.get_or_insert(0.0);
        if let Some(iv) = &mut self.initial_velocity {
            if iv.kind == InitialVelocityKind::CantileverMode {
                iv.k_l.get_or_insert(defaults::K_L);
            }
        }
        for p in self.probes.get_or_insert_with(Vec::new) {
            if let Some(a) = &mut p.analytic {
                a.clamp_x.get_or_insert(0.0);
            }
            if let Some(r) = &mut p.periodic {
                r.from.get_or_insert(0.0);
            }
        }
    }

    /// The numerics, defaults filled.
    pub fn numerics(&self) -> &SolidNumerics {
        self.numerics.as_ref().expect("defaults filled")
    }
}
