//! Uniform blocks, mirrored field by field from `shaders/common.wgsl` (and `prefix_sum.wgsl`). Every
//! field is 4 bytes and every struct a multiple of 16, so the WGSL uniform layout equals `#[repr(C)]`;
//! padding is written out as `_pad` fields.

use bytemuck::{Pod, Zeroable};

/// The constants of a run (`struct Params` of `common.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct Params {
    /// Grid lower corner (xyz); w unused.
    pub origin: [f32; 4],
    /// Cells along x, y, z (z = 1 in 2D); w = total cells.
    pub dims: [u32; 4],
    /// `1 / cell edge`.
    pub inv_cell: f32,
    /// Cells searched on each side.
    pub reach: u32,
    /// Fluid particles.
    pub n_fluid: u32,
    /// Wall particles.
    pub n_wall: u32,
    /// `1 / h`.
    pub inv_h: f32,
    /// Kernel normalisation `a_d`.
    pub norm: f32,
    /// 0 Wendland C2, 1 cubic spline.
    pub kernel_kind: u32,
    /// 2 or 3.
    pub dim: u32,
    /// Support squared.
    pub s2: f32,
    /// Particle mass.
    pub mass: f32,
    /// Rest density.
    pub rho0: f32,
    /// Sound speed.
    pub c0: f32,
    /// Tait `B = rho0 c0^2 / gamma`.
    pub eos_b: f32,
    /// Tait exponent.
    pub gamma: f32,
    /// `1 / gamma`.
    pub inv_gamma: f32,
    /// Smoothing length.
    pub h: f32,
    /// `4 m nu`.
    pub nu4m: f32,
    /// `eta^2`.
    pub eta2: f32,
    /// `2 m alpha c0 h`.
    pub av2mh: f32,
    /// `2 delta h c0 m`.
    pub delta_term: f32,
    /// 0 summation-corrected, 1 summation, 2 continuity.
    pub density: u32,
    /// 1: Adami wall pressure; 0: EOS walls.
    pub adami: u32,
    /// 1: no-slip walls.
    pub no_slip: u32,
    /// `1 / rho0` (the EOS multiplies by it).
    pub inv_rho0: f32,
    /// Structure particles (moving walls of a coupled run; 0 standalone).
    pub n_structure: u32,
    /// 1: the kernel-gradient corrected pressure gradient.
    pub corrected: u32,
    /// 1: the low-dissipation Riemann solver's term.
    pub riemann: u32,
    /// `-A h`, the shifting law's factor.
    pub shift_ah: f32,
    /// `W(dx)`, the shifting law's reference kernel value.
    pub w_dx: f32,
    /// Padding to 160 bytes.
    pub _pad3: u32,
    /// Padding to 160 bytes.
    pub _pad4: u32,
    /// Padding to 160 bytes.
    pub _pad5: u32,
}

/// What changes from step to step (`struct Step`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct Step {
    /// Gravity (xyz, z = 0 in 2D); w unused.
    pub gravity: [f32; 4],
    /// Half the step, for the kicks.
    pub half_dt: f32,
    /// The step, for the drift.
    pub dt: f32,
    /// Time since the coupling window's start at the step's end (the structure's motion).
    pub tau: f32,
    /// Padding to 32 bytes.
    pub _pad1: f32,
}

/// One level of the prefix sum (`struct ScanParams` of `prefix_sum.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct ScanParams {
    /// Elements at this level.
    pub n: u32,
    /// Padding to 16 bytes.
    pub _pad0: u32,
    /// Padding to 16 bytes.
    pub _pad1: u32,
    /// Padding to 16 bytes.
    pub _pad2: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sizes the WGSL structs have (naga's layout of `common.wgsl`, checked in `shaders`).
    #[test]
    fn sizes() {
        assert_eq!(std::mem::size_of::<Params>(), 160);
        assert_eq!(std::mem::size_of::<Step>(), 32);
        assert_eq!(std::mem::size_of::<ScanParams>(), 16);
    }
}
