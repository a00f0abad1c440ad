//! The adaptive time step: `dt = min(cfl h/(c0 + u_max), cfl sqrt(h/|a|_max), 0.125 h^2/nu)`
//! (physics.md, with `cfl = 0.25` by default).

use sph_core::Real;

/// The stable step for the current maximum speed and acceleration.
pub fn stable_dt(h: Real, c0: Real, nu: Real, cfl: Real, u_max: Real, a_max: Real) -> Real {
    let mut dt = cfl * h / (c0 + u_max);
    if a_max > 0.0 {
        dt = dt.min(cfl * (h / a_max).sqrt());
    }
    if nu > 0.0 {
        dt = dt.min(0.125 * h * h / nu);
    }
    dt
}
