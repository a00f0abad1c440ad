//! The low-dissipation Riemann solver of the pressure term (`numerics.riemann = "low-dissipation"`;
//! Zhang, Hu & Adams 2017, "A weakly compressible SPH method based on a low-dissipation Riemann
//! solver", J. Comput. Phys. 335, 605-620; SPHinXsys's default for free-surface flows).
//!
//! Each pair `i, j` is a one-dimensional Riemann problem along `e_ij = (x_i - x_j)/|x_i - x_j|`, its
//! left and right states `(rho_i, -v_i . e_ij, p_i)` and `(rho_j, -v_j . e_ij, p_j)`. The linearised
//! (acoustic) solver's interface pressure is the mean pressure plus `rho c (U_L - U_R) / 2`, where
//! `U_L - U_R = -v_ij . e_ij` is the speed at which the pair approaches; the low-dissipation limiter
//! replaces the sound speed by `beta = min(3 max(U_L - U_R, 0), c)`, so the dissipation is quadratic
//! in the approach speed, acts only under compression, and stays the acoustic one for a pair meeting
//! faster than `c/3`. With `rho = rho0` and `c = c0` (the weakly-compressible reference, as
//! SPHinXsys), the pressure term `-2 m P* / (rho_i rho_j) gradW_ij` reads
//!
//! `-m (p_i + p_j + D_ij)/(rho_i rho_j) gradW_ij`, `D_ij = rho0 du min(3 du, c0)`,
//! `du = max(-v_ij . r_ij, 0) / |r_ij|`,
//!
//! the central (standard) term plus `D_ij`, symmetric in `i, j`, so momentum stays conserved. It
//! replaces the artificial viscosity between fluid particles. Wall and structure pairs keep the
//! artificial viscosity: the Riemann problem against a wall is along the wall's normal (SPHinXsys's
//! wall term), which dummy particles do not carry, and taken along `e_iw` instead it drags every flow
//! along a wall (a particle approaches the wall particles ahead of it: the Buchner jet arrived 0.26 t*
//! late, docs/validation/riemann.md). With the corrected gradient `D_ij` acts along the plain
//! `gradW_ij`, like the viscous terms. The continuity density keeps its delta-SPH diffusion (the
//! paper's `U*` in the continuity equation is not used).

use sph_core::Real;

/// `D_ij` for a pair with `vr = v_ij . r_ij` at squared distance `r2` (0 unless the pair approaches,
/// `vr < 0`, which also means `r2 > 0`); the shaders' `riemann_dissipation` in the same order.
#[inline(always)]
pub fn dissipation(rho0: Real, c0: Real, vr: Real, r2: Real) -> Real {
    if vr < 0.0 {
        let du = -vr / r2.sqrt();
        rho0 * du * (3.0 * du).min(c0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The limiter's two regimes: quadratic (`3 rho0 du^2`) below `du = c0/3`, acoustic
    /// (`rho0 c0 du`, the linearised solver's own) above; nothing for pairs moving apart.
    #[test]
    fn limiter_regimes() {
        let (rho0, c0) = (1000.0, 30.0);
        // approach at 1 m/s along a pair 1 cm apart: du = 1
        let d = dissipation(rho0, c0, -0.01, 0.01 * 0.01);
        assert!((d - 3.0 * rho0).abs() < 1e-3 * 3.0 * rho0, "{d}");
        // approach at 20 m/s > c0/3: acoustic
        let d = dissipation(rho0, c0, -20.0 * 0.01, 0.01 * 0.01);
        assert!(
            (d - rho0 * c0 * 20.0).abs() < 1e-3 * rho0 * c0 * 20.0,
            "{d}"
        );
        assert_eq!(dissipation(rho0, c0, 0.5, 1e-4), 0.0);
        assert_eq!(dissipation(rho0, c0, 0.0, 0.0), 0.0);
    }
}
