//! Tait equation of state (K-6): `p = B [ (rho/rho0)^gamma - 1 ]`, `B = rho0 c0^2 / gamma`.

use sph_core::Real;

/// The Tait equation of state with its constants.
#[derive(Clone, Copy, Debug)]
pub struct Tait {
    rho0: Real,
    inv_rho0: Real,
    b: Real,
    gamma: Real,
    inv_gamma: Real,
}

impl Tait {
    /// `rho0` kg/m^3, `c0` m/s, `gamma`.
    pub fn new(rho0: Real, c0: Real, gamma: Real) -> Self {
        Self {
            rho0,
            inv_rho0: 1.0 / rho0,
            b: rho0 * c0 * c0 / gamma,
            gamma,
            inv_gamma: 1.0 / gamma,
        }
    }

    /// Pressure of density `rho`, Pa. `rho/rho0` is taken as `rho * (1/rho0)`: a multiplication is
    /// correctly rounded on every GPU API while a division need not be, and the EOS amplifies one ulp
    /// of it about `7 / (x^7 - 1)` times, so the GPU backend can only match with the same product.
    #[inline(always)]
    pub fn pressure(&self, rho: Real) -> Real {
        let x = rho * self.inv_rho0;
        if self.gamma == 7.0 {
            let x2 = x * x;
            let x4 = x2 * x2;
            self.b * (x4 * x2 * x - 1.0)
        } else {
            self.b * (x.powf(self.gamma) - 1.0)
        }
    }

    /// Density of pressure `p` (the inverse), kg/m^3. Tension beyond `-B` (possible for an
    /// extrapolated Adami wall pressure with plain summation) is floored at `y = 1e-6`, so the density
    /// stays positive (about 0.14 rho0) and the pair terms that divide by it stay finite.
    #[inline(always)]
    pub fn density(&self, p: Real) -> Real {
        let y = (p / self.b + 1.0).max(DENSITY_FLOOR);
        self.rho0 * y.powf(self.inv_gamma)
    }
}

/// Smallest `(rho/rho0)^gamma` the inverse EOS returns.
pub const DENSITY_FLOOR: Real = 1e-6;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_rest_state() {
        let e = Tait::new(1000.0, 20.0, 7.0);
        assert_eq!(e.pressure(1000.0), 0.0);
        for p in [0.0f32, 100.0, 3000.0, 2.0e4] {
            let rho = e.density(p);
            assert!((e.pressure(rho) - p).abs() < 1e-3 * p.max(1.0), "{p}");
        }
        // linearised: dp/drho = c0^2 at rho0
        let d = (e.pressure(1000.01) - e.pressure(999.99)) / 0.02;
        assert!((d - 400.0).abs() < 2.0, "{d}");
    }
}
