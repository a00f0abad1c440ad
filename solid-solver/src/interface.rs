//! How the SPH solid's interface particles (chosen by `solid_core::interface::surface_particles`: those
//! near the surface, by stable id) are packed for the fluid and take its forces.

use nalgebra::Vector3;

use crate::solver::Solid;

pub use solid_core::interface::surface_particles;

/// The interface array of `ids`: position, velocity, acceleration (xyz each, f32) per particle.
pub fn pack_state<const D: usize>(solid: &Solid<D>, ids: &[u32], out: &mut Vec<f32>) {
    out.clear();
    let (x, v, a) = (solid.positions(), solid.velocities(), solid.accelerations());
    for &i in ids {
        let i = i as usize;
        for w in [&x[i], &v[i], &a[i]] {
            out.extend(w.iter().map(|c| *c as f32));
        }
    }
}

/// Sets the external force of the `ids` particles from the fluid's array (xyz per particle, N); the
/// other particles get none.
pub fn apply_forces<const D: usize>(solid: &mut Solid<D>, ids: &[u32], forces: &[f32]) {
    let ext = solid.external_force_mut();
    for (k, &i) in ids.iter().enumerate() {
        ext[i as usize] = Vector3::new(
            forces[3 * k] as f64,
            forces[3 * k + 1] as f64,
            forces[3 * k + 2] as f64,
        );
    }
}
