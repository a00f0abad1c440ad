//! The resolved physical and numerical parameters of a fluid run, in the solver's `f32`.

use sph_core::kernel::Kernel;
use sph_core::lattice::Aabb;
use sph_core::{Real, Vect};

use crate::case::{
    DensityMethod, PressureGradient, Riemann, Shifting, StructurePressure, WallPressure,
    WallVelocity,
};

/// Everything the per-particle sums need.
#[derive(Clone, Debug)]
pub struct FluidParams<const D: usize> {
    /// Initial spacing `dx`, m.
    pub dx: Real,
    /// The kernel (with `h`).
    pub kernel: Kernel,
    /// Rest density `rho0`, kg/m^3.
    pub rho0: Real,
    /// Sound speed `c0`, m/s.
    pub c0: Real,
    /// Tait exponent.
    pub gamma: Real,
    /// Kinematic viscosity `nu`, m^2/s.
    pub nu: Real,
    /// Monaghan `alpha`.
    pub alpha: Real,
    /// delta-SPH coefficient.
    pub delta: Real,
    /// `eta^2 = (0.1 h)^2`, m^2.
    pub eta2: Real,
    /// Particle mass (fluid and wall), kg: `rho0 / sum_j W_ij` over the initial lattice, so that
    /// summation density is exactly `rho0` there (see `sph_core::kernel::lattice_sum`).
    pub mass: Real,
    /// Gravity, m/s^2.
    pub gravity: Vect<D>,
    /// Density method.
    pub density: DensityMethod,
    /// Wall pressure method.
    pub wall_pressure: WallPressure,
    /// Structure particle pressure (coupled runs).
    pub structure_pressure: StructurePressure,
    /// Wall velocity in viscous terms.
    pub wall_velocity: WallVelocity,
    /// Pressure gradient form.
    pub pressure_gradient: PressureGradient,
    /// Particle shifting.
    pub shifting: Shifting,
    /// The pressure term's Riemann solver.
    pub riemann: Riemann,
    /// The shifting law's `A`.
    pub shifting_coefficient: Real,
    /// Time-step coefficient.
    pub cfl: Real,
    /// Steps between reorders.
    pub reorder_every: u32,
    /// Coupled runs: the box of the structure's cell list (`fluid.structure_region`; `None`: the
    /// domain, and no containment check).
    pub structure_region: Option<Aabb<D>>,
    /// Standalone runs with moving walls and no `structure_region`: the box their path sweeps to the
    /// end time; only the fixed walls within two kernel supports of it have wall sums that follow
    /// them. (The structure's cell list still covers the domain, so a restart to another end time
    /// sums in the same order, bit for bit.)
    pub moving_reach: Option<Aabb<D>>,
}

impl<const D: usize> FluidParams<D> {
    /// Smoothing length `h`, m.
    pub fn h(&self) -> Real {
        self.kernel.h()
    }
}

#[cfg(test)]
pub(crate) mod testing {
    //! Parameters and random numbers for the unit tests.

    use super::*;
    use crate::case::{DensityMethod, PressureGradient, Riemann, Shifting, StructurePressure};
    use sph_core::kernel::{lattice_sum, KernelKind};

    /// 2D water at `dx` = 1 cm, Wendland at `h = 1.3 dx`, `c0` = 10 m/s, no gravity, the case
    /// defaults for the methods (tests change what they exercise with struct-update syntax).
    pub(crate) fn params_2d() -> FluidParams<2> {
        let dx = 0.01;
        let kernel = Kernel::new(KernelKind::WendlandC2, 1.3 * dx, 2);
        FluidParams {
            dx,
            kernel,
            rho0: 1000.0,
            c0: 10.0,
            gamma: 7.0,
            nu: 1e-3,
            alpha: 0.1,
            delta: 0.1,
            eta2: (0.1 * kernel.h()).powi(2),
            mass: (1000.0 / lattice_sum(&kernel, dx, 2)) as Real,
            gravity: Vect::<2>::zeros(),
            density: DensityMethod::SummationCorrected,
            wall_pressure: WallPressure::Eos,
            structure_pressure: StructurePressure::Adami,
            wall_velocity: WallVelocity::FreeSlip,
            pressure_gradient: PressureGradient::Standard,
            shifting: Shifting::None,
            riemann: Riemann::None,
            shifting_coefficient: 4.0,
            cfl: 0.25,
            reorder_every: 20,
            structure_region: None,
            moving_reach: None,
        }
    }

    /// A linear congruential generator from `seed`: uniform numbers in [-0.5, 0.5).
    pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f32 {
        let mut seed = seed;
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 40) as f32 / (1u64 << 24) as f32) - 0.5
        }
    }
}
