//! Formulas shared by the backends (physics.md, "Fluid"): the resolved parameters, the equation of
//! state and the time-step limits. The per-particle sums live in the backends.

pub mod correction;
pub mod eos;
pub mod params;
pub mod riemann;
pub mod timestep;
