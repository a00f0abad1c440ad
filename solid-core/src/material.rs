//! Elastic moduli: a case gives exactly one of the pairs (`youngs_modulus`, `poisson_ratio`) or
//! (`bulk_modulus`, `shear_modulus`); the other pair follows from isotropic linear elasticity:
//! `K = E / (3 (1 - 2 nu))`, `G = E / (2 (1 + nu))`, and back `E = 9 K G / (3 K + G)`,
//! `nu = (3 K - 2 G) / (2 (3 K + G))`.

use serde::Serialize;
use spillway_infra::case::Checker;

use crate::case::SolidSection;

/// An isotropic linear-elastic material, every modulus resolved.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Material {
    /// Density `rho_s`, kg/m^3.
    pub density: f64,
    /// Young's modulus `E`, Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio `nu`.
    pub poisson_ratio: f64,
    /// Bulk modulus `K`, Pa.
    pub bulk_modulus: f64,
    /// Shear modulus `G`, Pa.
    pub shear_modulus: f64,
    /// 2D plane stress (`solid.plane = "stress"`): `lambda` is the plane-stress
    /// `2 lambda G / (lambda + 2 G)`; otherwise plane strain (and 3D) use the 3D `lambda`.
    pub plane_stress: bool,
}

impl Material {
    /// From `E` and `nu` (`nu` in (-1, 0.5)).
    pub fn from_e_nu(density: f64, e: f64, nu: f64) -> Self {
        Self {
            density,
            youngs_modulus: e,
            poisson_ratio: nu,
            bulk_modulus: e / (3.0 * (1.0 - 2.0 * nu)),
            shear_modulus: e / (2.0 * (1.0 + nu)),
            plane_stress: false,
        }
    }

    /// From `K` and `G` (both positive).
    pub fn from_k_g(density: f64, k: f64, g: f64) -> Self {
        Self {
            density,
            youngs_modulus: 9.0 * k * g / (3.0 * k + g),
            poisson_ratio: (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)),
            bulk_modulus: k,
            shear_modulus: g,
            plane_stress: false,
        }
    }

    /// Sound speed `c_s = sqrt((K + 4G/3) / rho)` (the P-wave speed), m/s.
    pub fn sound_speed(&self) -> f64 {
        ((self.bulk_modulus + 4.0 * self.shear_modulus / 3.0) / self.density).sqrt()
    }

    /// `c0 = sqrt(K / rho)` (the speed Gray et al. scale the plate's initial velocity with), m/s.
    pub fn bulk_sound_speed(&self) -> f64 {
        (self.bulk_modulus / self.density).sqrt()
    }

    /// Plane-strain modulus `E' = E / (1 - nu^2)`, Pa.
    pub fn plane_strain_modulus(&self) -> f64 {
        self.youngs_modulus / (1.0 - self.poisson_ratio * self.poisson_ratio)
    }

    /// The modulus of a beam's bending stiffness `E' I`: `E / (1 - nu^2)` in plane strain (and for a
    /// plate), `E` in plane stress, Pa.
    pub fn beam_modulus(&self) -> f64 {
        if self.plane_stress {
            self.youngs_modulus
        } else {
            self.plane_strain_modulus()
        }
    }

    /// Lame's first parameter as the stress law uses it: `lambda = K - 2G/3` (3D and plane strain),
    /// `2 lambda G / (lambda + 2 G)` in plane stress (so that `sigma_zz = 0`), Pa.
    pub fn lambda(&self) -> f64 {
        let l = self.bulk_modulus - 2.0 * self.shear_modulus / 3.0;
        if self.plane_stress {
            let g = self.shear_modulus;
            2.0 * l * g / (l + 2.0 * g)
        } else {
            l
        }
    }

    /// Checks the material keys of `s` (found under `prefix`, e.g. `"solid"`) and resolves them. Every
    /// problem is recorded in `ck`, located at its key; `None` if any.
    pub fn check(s: &SolidSection, prefix: &str, ck: &mut Checker) -> Option<Self> {
        let key = |k: &str| format!("{prefix}.{k}");
        // Ranges of whatever is given, so that every error shows at once.
        let mut ok = ck.positive(&key("density"), s.density, "kg/m^3");
        for (name, v) in [
            ("youngs_modulus", s.youngs_modulus),
            ("bulk_modulus", s.bulk_modulus),
            ("shear_modulus", s.shear_modulus),
        ] {
            if let Some(v) = v {
                ok &= ck.positive(&key(name), v, "Pa");
            }
        }
        if let Some(nu) = s.poisson_ratio {
            ok &= ck.in_range(&key("poisson_ratio"), nu, -1.0, 0.5, true);
        }
        let en = s.youngs_modulus.is_some() || s.poisson_ratio.is_some();
        let kg = s.bulk_modulus.is_some() || s.shear_modulus.is_some();
        if en && kg {
            let given: Vec<&str> = [
                ("youngs_modulus", s.youngs_modulus),
                ("poisson_ratio", s.poisson_ratio),
                ("bulk_modulus", s.bulk_modulus),
                ("shear_modulus", s.shear_modulus),
            ]
            .iter()
            .filter(|(_, v)| v.is_some())
            .map(|(n, _)| *n)
            .collect();
            // Located at the first given key of the second pair that has no error yet (a key with a
            // range error would swallow a second message).
            let msg = format!(
                "give exactly one pair of moduli, (youngs_modulus, poisson_ratio) or (bulk_modulus, shear_modulus); this case gives {}",
                given.join(", ")
            );
            let at = [
                "bulk_modulus",
                "shear_modulus",
                "youngs_modulus",
                "poisson_ratio",
            ]
            .iter()
            .map(|k| key(k))
            .find(|k| given.iter().any(|g| k.ends_with(g)) && !ck.has_error(k));
            if let Some(k) = at {
                ck.error(&k, msg);
            }
            return None;
        }
        if !en && !kg {
            ck.error(
                &key("youngs_modulus"),
                "the material needs moduli: give (youngs_modulus, poisson_ratio) or (bulk_modulus, shear_modulus)",
            );
            return None;
        }
        let pairs = if en {
            [
                ("youngs_modulus", s.youngs_modulus),
                ("poisson_ratio", s.poisson_ratio),
            ]
        } else {
            [
                ("bulk_modulus", s.bulk_modulus),
                ("shear_modulus", s.shear_modulus),
            ]
        };
        for (x, y) in [(pairs[0], pairs[1]), (pairs[1], pairs[0])] {
            if x.1.is_none() {
                ck.error(
                    &key(x.0),
                    format!(
                        "missing: `{}` is given, so `{}` is needed with it",
                        y.0, x.0
                    ),
                );
                ok = false;
            }
        }
        if !ok {
            return None;
        }
        let (a, b) = (pairs[0].1?, pairs[1].1?);
        let mut m = if en {
            Self::from_e_nu(s.density, a, b)
        } else {
            Self::from_k_g(s.density, a, b)
        };
        m.plane_stress = s.plane == Some(crate::case::PlaneModel::Stress);
        Some(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two parameterisations agree (round trip), and the plate's values match Gray et al. 2001
    /// (E = 2e6, nu = 0.3975: K = 3.2520e6 Pa, G = 7.1556e5 Pa).
    #[test]
    fn moduli_round_trip() {
        let a = Material::from_e_nu(1000.0, 2.0e6, 0.3975);
        assert!((a.bulk_modulus - 3.252e6).abs() < 1e3, "{}", a.bulk_modulus);
        assert!(
            (a.shear_modulus - 7.1556e5).abs() < 1e1,
            "{}",
            a.shear_modulus
        );
        let b = Material::from_k_g(1000.0, a.bulk_modulus, a.shear_modulus);
        assert!((b.youngs_modulus / 2.0e6 - 1.0).abs() < 1e-12);
        assert!((b.poisson_ratio - 0.3975).abs() < 1e-12);
    }
}
