// Shared by every stage: prepended to each stage's source on the host (WGSL has no include).
// Mirrors `fluid_solver::gpu::uniforms::{Params, Step}` field by field (keep both in step).
// Vectors are vec4<f32> in 2D and 3D alike: z = 0 in 2D, w unused (0).

struct Params {
    origin: vec4<f32>,   // grid lower corner (xyz), w unused
    dims: vec4<u32>,     // cells along x, y, z (z = 1 in 2D); w = total cells
    inv_cell: f32,       // 1 / cell edge
    reach: u32,          // cells searched on each side
    n_fluid: u32,
    n_wall: u32,
    inv_h: f32,
    norm: f32,           // kernel normalisation a_d
    kernel_kind: u32,    // 0 Wendland C2, 1 cubic spline
    dim: u32,            // 2 or 3
    s2: f32,             // support^2
    mass: f32,
    rho0: f32,
    c0: f32,
    eos_b: f32,          // rho0 c0^2 / gamma
    gamma: f32,
    inv_gamma: f32,
    h: f32,
    nu4m: f32,           // 4 m nu
    eta2: f32,           // (0.1 h)^2
    av2mh: f32,          // 2 m alpha c0 h
    delta_term: f32,     // 2 delta h c0 m
    density: u32,        // 0 summation-corrected, 1 summation, 2 continuity
    adami: u32,          // 1: Adami wall pressure, 0: EOS walls
    no_slip: u32,        // 1: no-slip walls in the viscous term
    inv_rho0: f32,       // 1 / rho0 (the EOS multiplies by it)
    n_structure: u32,    // structure particles (moving walls of a coupled run; 0 standalone)
    corrected: u32,      // 1: kernel-gradient corrected pressure gradient (physics::correction)
    riemann: u32,        // 1: the low-dissipation Riemann solver's term (physics::riemann)
    shift_ah: f32,       // -A h, the shifting law's factor (shifting.wgsl)
    w_dx: f32,           // W(dx), the shifting law's reference kernel value
    _pad3: u32,
    _pad4: u32,
    _pad5: u32,
}

struct Step {
    gravity: vec4<f32>,
    half_dt: f32,
    dt: f32,
    tau: f32,            // time since the coupling window's start at the step's end
    _pad1: f32,
}

// W(r), as sph_core::kernel::Kernel::w (same operation order).
fn kernel_w(r: f32) -> f32 {
    let q = r * prm.inv_h;
    if (prm.kernel_kind == 0u) {
        let t = max(1.0 - 0.5 * q, 0.0);
        let t2 = t * t;
        return prm.norm * t2 * t2 * (2.0 * q + 1.0);
    }
    if (q >= 2.0) {
        return 0.0;
    }
    if (q < 1.0) {
        return prm.norm * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    }
    let t = 2.0 - q;
    return prm.norm * 0.25 * t * t * t;
}

// W'(r)/r, as Kernel::grad_factor.
fn kernel_gf(r: f32) -> f32 {
    let q = r * prm.inv_h;
    let inv_h2 = prm.inv_h * prm.inv_h;
    if (prm.kernel_kind == 0u) {
        let t = max(1.0 - 0.5 * q, 0.0);
        return -5.0 * prm.norm * t * t * t * inv_h2;
    }
    if (q >= 2.0) {
        return 0.0;
    }
    if (q < 1.0) {
        return prm.norm * (-3.0 + 2.25 * q) * inv_h2;
    }
    if (q > 1e-12) {
        let t = 2.0 - q;
        return -0.75 * prm.norm * t * t / q * inv_h2;
    }
    return 0.0;
}

// Tait pressure, as physics::eos::Tait::pressure.
// x = rho * (1/rho0), a multiplication (correctly rounded everywhere; WGSL allows a division
// 2.5 ulp, and the EOS amplifies an ulp of x about 7/(x^7 - 1) times, ~1e-5 of the largest pressure).
fn tait_pressure(rho: f32) -> f32 {
    let x = rho * prm.inv_rho0;
    if (prm.gamma == 7.0) {
        let x2 = x * x;
        let x4 = x2 * x2;
        return prm.eos_b * (x4 * x2 * x - 1.0);
    }
    return prm.eos_b * (pow(x, prm.gamma) - 1.0);
}

// Inverse of the EOS, as Tait::density.
fn tait_density(p: f32) -> f32 {
    // floored as physics::eos::DENSITY_FLOOR, so the density stays positive under strong tension
    let y = max(p / prm.eos_b + 1.0, 1e-6);
    return prm.rho0 * pow(y, prm.inv_gamma);
}

// The correction matrices B (physics::correction), symmetric, two vec4 per fluid particle:
// (xx, yy, zz, xy), (xz, yz, 0, 0). `corr_apply` is B g, each row summed left to right as nalgebra's
// product on the CPU (in 2D the z terms add exact zeros).
fn corr_apply(c0: vec4<f32>, c1: vec4<f32>, g: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        c0.x * g.x + c0.w * g.y + c1.x * g.z,
        c0.w * g.x + c0.y * g.y + c1.y * g.z,
        c1.x * g.x + c1.y * g.y + c0.z * g.z,
        0.0
    );
}

// M's contribution of a neighbour at r with `W'(r)/r` = gf and volume v: m -= (r r^T) (v gf), as
// cpu::correction (the products r_a r_b first).
fn moment_add(m0: ptr<function, vec4<f32>>, m1: ptr<function, vec4<f32>>, r: vec4<f32>, s: f32) {
    *m0 -= vec4<f32>(r.x * r.x, r.y * r.y, r.z * r.z, r.x * r.y) * s;
    *m1 -= vec4<f32>(r.x * r.z, r.y * r.z, 0.0, 0.0) * s;
}

// B from M, as physics::correction::correction: the identity where det(M) <= 0.2^D, M^-1 from
// det = 0.4^D, (w M + (1 - w) I)^-1 between, w linear in det.
fn correction_of(m0_in: vec4<f32>, m1_in: vec4<f32>) -> array<vec4<f32>, 2> {
    let ident = array<vec4<f32>, 2>(vec4<f32>(1.0, 1.0, 1.0, 0.0), vec4<f32>(0.0));
    let three = prm.dim == 3u;
    var det = m0_in.x * m0_in.y - m0_in.w * m0_in.w;
    if (three) {
        det = m0_in.x * (m0_in.y * m0_in.z - m1_in.y * m1_in.y)
            - m0_in.w * (m0_in.w * m0_in.z - m1_in.y * m1_in.x)
            + m1_in.x * (m0_in.w * m1_in.y - m0_in.y * m1_in.x);
    }
    // (NaN fails the test too; an infinite det gives c = inf, w = 1, and the inverse test below)
    if (!(det > 0.0) || det > 3.0e38) {
        return ident;
    }
    // det^(1/D) from 0.2 to 0.4: det from 0.2^D to 0.4^D
    var lo = 0.04;
    var hi = 0.16;
    if (three) {
        lo = 0.008;
        hi = 0.064;
    }
    let w = clamp((det - lo) / (hi - lo), 0.0, 1.0);
    if (w <= 0.0) {
        return ident;
    }
    var m0 = m0_in;
    var m1 = m1_in;
    if (w < 1.0) {
        let u = 1.0 - w;
        m0 = vec4<f32>(m0_in.x * w + u, m0_in.y * w + u, m0_in.z * w + u, m0_in.w * w);
        m1 = vec4<f32>(m1_in.x * w, m1_in.y * w, 0.0, 0.0);
    }
    var d = m0.x * m0.y - m0.w * m0.w;
    if (three) {
        d = m0.x * (m0.y * m0.z - m1.y * m1.y)
            - m0.w * (m0.w * m0.z - m1.y * m1.x)
            + m1.x * (m0.w * m1.y - m0.y * m1.x);
    }
    if (d == 0.0 || !(abs(d) < 3.0e38)) {
        return ident;
    }
    let inv = 1.0 / d;
    if (!three) {
        return array<vec4<f32>, 2>(
            vec4<f32>(m0.y * inv, m0.x * inv, 0.0, -m0.w * inv),
            vec4<f32>(0.0)
        );
    }
    // cofactors (physics::correction::inverse's order)
    let xx = (m0.y * m0.z - m1.y * m1.y) * inv;
    let yy = (m0.z * m0.x - m1.x * m1.x) * inv;
    let zz = (m0.x * m0.y - m0.w * m0.w) * inv;
    let xy = (m1.y * m1.x - m0.z * m0.w) * inv;
    let xz = (m0.w * m1.y - m1.x * m0.y) * inv;
    let yz = (m1.x * m0.w - m0.x * m1.y) * inv;
    return array<vec4<f32>, 2>(vec4<f32>(xx, yy, zz, xy), vec4<f32>(xz, yz, 0.0, 0.0));
}

// The low-dissipation Riemann solver's D_ij = rho0 du min(3 du, c0), du = max(-vr, 0)/|r|, as
// physics::riemann::dissipation (same operation order); vr = v_ij . r_ij.
fn riemann_dissipation(vr: f32, r2: f32) -> f32 {
    if (vr < 0.0) {
        let du = -vr / sqrt(r2);
        return prm.rho0 * du * min(3.0 * du, prm.c0);
    }
    return 0.0;
}

// The acceleration of fluid particle i due to wall (or structure) particle w, added to `*a` in the
// order of cpu::forces::wall_pair: pressure and artificial viscosity, then the laminar viscosity with
// the wall's viscous velocity `vw_visc`; r = x_i - x_w, gf = W'(|r|)/|r|, `sw` the wall particle's mass
// over the fluid's (1 for fixed walls: every term is linear in it). The wall feels -m times it. With
// the corrected gradient (`prm.corrected`) the pressure term is along B_i gradW (`bi0`, `bi1`: B_i). The
// artificial viscosity acts here with the Riemann solver too (no wall term: physics::riemann).
fn wall_pair(
    a: ptr<function, vec4<f32>>,
    r: vec4<f32>,
    r2: f32,
    gf: f32,
    vi: vec4<f32>,
    rhoi: f32,
    pi: f32,
    inv_rhoi: f32,
    vw: vec4<f32>,
    vw_visc: vec4<f32>,
    rhow: f32,
    pw: f32,
    sw: f32,
    bi0: vec4<f32>,
    bi1: vec4<f32>,
) {
    let grad = r * gf;
    let vr = dot(vi - vw, r);
    let inv_sum = 1.0 / (rhoi + rhow);
    let inv_r2e = 1.0 / (r2 + prm.eta2);
    let pres = -prm.mass * (pi + pw) * inv_rhoi / rhow;
    let visc = prm.av2mh * min(vr, 0.0) * inv_r2e * inv_sum;
    if (prm.corrected == 1u) {
        *a += corr_apply(bi0, bi1, grad) * (pres * sw);
        *a += grad * (visc * sw);
    } else {
        *a += grad * ((pres + visc) * sw);
    }
    *a += (vi - vw_visc) * (prm.nu4m * gf * r2 * inv_sum * inv_r2e * sw);
}

// Cell coordinates, clamped into the grid, as CellGrid::cell_coords (negative and NaN offsets go to 0).
fn cell_coords(x: vec4<f32>) -> vec3<u32> {
    var c = vec3<u32>(0u);
    for (var d = 0u; d < 3u; d++) {
        var f = (x[d] - prm.origin[d]) * prm.inv_cell;
        f = select(0.0, f, f > 0.0);
        c[d] = u32(min(f, f32(prm.dims[d] - 1u)));
    }
    return c;
}

// Linear cell index, x fastest.
fn cell_linear(c: vec3<u32>) -> u32 {
    return (c.z * prm.dims.y + c.y) * prm.dims.x + c.x;
}

// The block of cells a neighbour search around `x` visits (lo..=hi per axis), as
// CellGrid::for_each_candidate: rows along x are contiguous, visited z outer, y inner.
struct SearchBox {
    lo: vec3<u32>,
    hi: vec3<u32>,
}

fn search_box(x: vec4<f32>) -> SearchBox {
    let c = cell_coords(x);
    let r = vec3<u32>(prm.reach);
    return SearchBox(c - min(c, r), min(c + r, prm.dims.xyz - vec3<u32>(1u)));
}

// The same three for another grid (the structure's cell list of a coupled run, `sgrid`).
fn cell_coords_g(g: Params, x: vec4<f32>) -> vec3<u32> {
    var c = vec3<u32>(0u);
    for (var d = 0u; d < 3u; d++) {
        var f = (x[d] - g.origin[d]) * g.inv_cell;
        f = select(0.0, f, f > 0.0);
        c[d] = u32(min(f, f32(g.dims[d] - 1u)));
    }
    return c;
}

fn cell_linear_g(g: Params, c: vec3<u32>) -> u32 {
    return (c.z * g.dims.y + c.y) * g.dims.x + c.x;
}

fn search_box_g(g: Params, x: vec4<f32>) -> SearchBox {
    let c = cell_coords_g(g, x);
    let r = vec3<u32>(g.reach);
    return SearchBox(c - min(c, r), min(c + r, g.dims.xyz - vec3<u32>(1u)));
}
