//! Neighbour lists and summation density (K-2).
//!
//! One pass over the cell-list candidates of each fluid particle finds its neighbours within the
//! support, stores them with their `W'(r)/r` for the force pass (which then touches only true
//! neighbours and takes no square root), and sums `rho_i = sum_j m_j W_ij` over fluid and wall
//! neighbours, self included. With `summation-corrected`, `rho_i = max(rho_i, rho0)` (free-surface
//! particles, whose kernel is truncated, are not left in tension; SPHinXsys's free-surface
//! re-initialisation). With `continuity` the lists are built and the density left alone.
//!
//! Candidates are filtered a row of cells at a time by [`sph_core::filter`], without branches, from
//! the grid's copy of the positions in cell order (eight candidates at a time on x86-64-v3), since
//! about half of them lie outside the support; the buffer's room is checked once per row (a particle
//! whose rows could overflow it takes the plain loop, with the same result).

use rayon::prelude::*;
use sph_core::filter::LANES;
use sph_core::grid::CellGrid;
use sph_core::isa::Simd;
use sph_core::kernel::{Kernel, KernelKind};
use sph_core::{Real, Vect};

use super::CpuFluid;
use crate::case::DensityMethod;

/// Particles per list chunk (the unit of parallel work of the density and force passes).
pub(crate) const CHUNK: usize = 256;

/// Neighbours of the particles of one chunk: particle `k`'s fluid neighbours are
/// `j[offs[2k]..offs[2k+1]]`, its wall neighbours `j[offs[2k+1]..offs[2k+2]]`, each with `W'(r)/r` in
/// `gf` at the same index.
#[derive(Clone, Debug, Default)]
pub(crate) struct ChunkLists {
    pub j: Vec<u32>,
    pub gf: Vec<Real>,
    pub offs: Vec<u32>,
}

impl ChunkLists {
    /// The index ranges of particle `k`'s fluid and wall neighbours in `j` and `gf`.
    pub fn ranges(&self, k: usize) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let (f0, f1, w1) = (
            self.offs[2 * k] as usize,
            self.offs[2 * k + 1] as usize,
            self.offs[2 * k + 2] as usize,
        );
        (f0..f1, f1..w1)
    }
}

/// Candidates one particle can take without the slow path.
const BUF: usize = 512;

/// Scratch of [`gather`], allocated once per chunk (zeroing it per particle cost 15% of a step).
struct Scratch {
    j: Box<[u32; BUF + LANES]>,
    r2: Box<[Real; BUF + LANES]>,
    w: Box<[Real; BUF]>,
    gf: Box<[Real; BUF]>,
}

impl Scratch {
    fn new() -> Self {
        Self {
            j: Box::new([0; BUF + LANES]),
            r2: Box::new([0.0; BUF + LANES]),
            w: Box::new([0.0; BUF]),
            gf: Box::new([0.0; BUF]),
        }
    }
}

/// `W` and `W'(r)/r` of the `n` neighbours at the squared distances `r2`, into `w` and `gf`: a loop
/// without stores to the lists or a sum carried from one neighbour to the next, which the compiler
/// runs four neighbours at a time (the kernel's kind chosen once, outside the loop).
#[inline(always)]
fn evaluate(k: &Kernel, r2: &[Real], w: &mut [Real], gf: &mut [Real]) {
    match k.kind() {
        KernelKind::WendlandC2 => {
            for ((r2, w), gf) in r2.iter().zip(w.iter_mut()).zip(gf.iter_mut()) {
                let r = r2.sqrt();
                *w = k.w_wendland(r);
                *gf = k.grad_factor_wendland(r);
            }
        }
        KernelKind::CubicSpline => {
            for ((r2, w), gf) in r2.iter().zip(w.iter_mut()).zip(gf.iter_mut()) {
                let r = r2.sqrt();
                *w = k.w(r);
                *gf = k.grad_factor(r);
            }
        }
    }
}

/// Appends the neighbours of `xi` among `pos` (within `s2`, except `skip`) to `list`, each as its
/// index plus `offset` (the structure's cell list indexes the walls from `structure_start`); returns
/// `sum W`, each term times the neighbour's mass scale when `scale` is given (walls of unequal mass,
/// indexed as `pos`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gather<const D: usize>(
    grid: &CellGrid<D>,
    pos: &[Vect<D>],
    scale: Option<&[Real]>,
    offset: u32,
    xi: &Vect<D>,
    skip: usize,
    k: &Kernel,
    s2: Real,
    list: &mut ChunkLists,
    scratch: &mut Scratch,
    simd: Simd,
) -> Real {
    if !grid.has_candidates(xi) {
        // no particle of this grid within reach (the walls or the structure, for most fluid
        // particles): the sum and the lists as the loops below would leave them
        return if skip < pos.len() { k.w(0.0) } else { 0.0 };
    }
    let weight = |j: usize| scale.map_or(1.0, |s| s[j]);
    let bj = &mut *scratch.j;
    let br = &mut *scratch.r2;
    let mut n = 0usize;
    let mut overflow = false;
    // the grid's copy of the positions in cell order (every grid of `CpuFluid::new` keeps one),
    // eight candidates at a time where the processor can (`sph_core::filter`: the same neighbours
    // in the same order, the same bits)
    let view = grid
        .sorted_view()
        .expect("the CPU fluid's grids keep their positions (CpuFluid::new)");
    grid.for_each_candidate_span(
        xi,
        #[inline(always)]
        |lo, hi| {
            // room for the whole row checked once: every slot the filter writes is in the buffer
            if overflow || n + (hi - lo) > BUF {
                overflow = true;
                return;
            }
            n = view.filter(simd, xi, (lo, hi), s2, skip, bj, br, n);
        },
    );
    let mut sum = if skip < pos.len() { k.w(0.0) } else { 0.0 };
    if overflow {
        // Rare (heavily clumped particles): the plain loop.
        grid.for_each_candidate(xi, |j| {
            let r2 = (xi - pos[j]).norm_squared();
            if r2 < s2 && j != skip {
                let r = r2.sqrt();
                sum += k.w(r) * weight(j);
                list.j.push(j as u32 + offset);
                list.gf.push(k.grad_factor(r));
            }
        });
        return sum;
    }
    let (bw, bg) = (&mut scratch.w[..n], &mut scratch.gf[..n]);
    evaluate(k, &br[..n], bw, bg);
    // the sum in the neighbours' order, as before the evaluation was split off
    match scale {
        None => sum = bw.iter().fold(sum, |s, &w| s + w),
        Some(s) => {
            for (&w, &j) in bw.iter().zip(&bj[..n]) {
                sum += w * s[j as usize];
            }
        }
    }
    list.j.extend(bj[..n].iter().map(|&j| j + offset));
    list.gf.extend_from_slice(bg);
    sum
}

impl<const D: usize> CpuFluid<D> {
    /// Builds the neighbour lists; with a summation method, also the densities; with `pressure`, each
    /// particle's EOS pressure and `1 / rho` from its density (new or kept) in the same pass.
    pub(crate) fn neighbours_and_density(&mut self, pressure: bool) {
        let k = self.params.kernel;
        let s2 = k.support() * k.support();
        let m = self.params.mass;
        let rho0 = self.params.rho0;
        let method = self.params.density;
        let n = self.fluid.len();
        let start = self.structure_start;
        let (pos, wpos, spos) = (
            &self.fluid.pos,
            &self.walls.pos[..start],
            &self.walls.pos[start..],
        );
        let sscale = self.walls.mass_scale.as_deref().map(|s| &s[start..]);
        let (fg, wg, sg) = (&self.fluid_grid, &self.wall_grid, &self.structure_grid);
        let eos = self.eos;
        self.lists
            .resize_with(n.div_ceil(CHUNK), ChunkLists::default);
        self.inv_rho.resize(n, 0.0);
        self.fluid
            .rho
            .par_chunks_mut(CHUNK)
            .zip(self.fluid.p.par_chunks_mut(CHUNK))
            .zip(self.inv_rho.par_chunks_mut(CHUNK))
            .zip(self.lists.par_iter_mut())
            .enumerate()
            .for_each(|(c, (((rho_c, p_c), inv_c), list))| {
                // compiled for x86-64-v3 too, chosen at run time; the same bits (`sph_core::isa`)
                sph_core::isa::fast_with(
                    #[inline(always)]
                    |simd| {
                        list.j.clear();
                        list.gf.clear();
                        list.offs.clear();
                        list.offs.push(0);
                        let mut scratch = Scratch::new();
                        for (kk, rho) in rho_c.iter_mut().enumerate() {
                            let i = c * CHUNK + kk;
                            let xi = pos[i];
                            let sum_f =
                                gather(fg, pos, None, 0, &xi, i, &k, s2, list, &mut scratch, simd);
                            list.offs.push(list.j.len() as u32);
                            // fixed walls, then the structure (the wall list holds both, in
                            // this order)
                            let sum_w = gather(
                                wg,
                                wpos,
                                None,
                                0,
                                &xi,
                                usize::MAX,
                                &k,
                                s2,
                                list,
                                &mut scratch,
                                simd,
                            );
                            let sum_s = gather(
                                sg,
                                spos,
                                sscale,
                                start as u32,
                                &xi,
                                usize::MAX,
                                &k,
                                s2,
                                list,
                                &mut scratch,
                                simd,
                            );
                            list.offs.push(list.j.len() as u32);
                            let r = m * (sum_f + (sum_w + sum_s));
                            match method {
                                DensityMethod::SummationCorrected => *rho = r.max(rho0),
                                DensityMethod::Summation => *rho = r,
                                DensityMethod::Continuity => {}
                            }
                            if pressure {
                                p_c[kk] = eos.pressure(*rho);
                                inv_c[kk] = 1.0 / *rho;
                            }
                        }
                    },
                )
            });
    }

    /// The wall-wall part of each wall particle's summation density: `sum_k s_k W(x_w - x_k)` over
    /// the fixed walls (self included; `s_k` = 1), then over the structure (`s_k` its mass scale),
    /// the fixed walls' own part taken from `fixed_sums`, their structure part computed for the fixed
    /// walls the structure can reach. Recomputed whenever the structure moves.
    pub(crate) fn init_wall_sums(&mut self) {
        let k = &self.params.kernel;
        let start = self.structure_start;
        let w = &self.walls;
        let (fixed, structure) = (&w.pos[..start], &w.pos[start..]);
        let sscale = w.mass_scale.as_deref().map(|s| &s[start..]);
        let mut sums = self.fixed_sums.clone();
        if !structure.is_empty() {
            match &self.near_walls {
                None => {
                    let fs = sums_over(k, &self.structure_grid, structure, sscale, fixed);
                    for (a, b) in sums.iter_mut().zip(fs) {
                        *a += b;
                    }
                }
                Some(near) => {
                    // the other fixed walls are beyond the structure's reach (its region)
                    let x: Vec<Vect<D>> = near.iter().map(|&i| fixed[i as usize]).collect();
                    let fs = sums_over(k, &self.structure_grid, structure, sscale, &x);
                    for (&i, b) in near.iter().zip(fs) {
                        sums[i as usize] += b;
                    }
                }
            }
            let sf = sums_over(k, &self.wall_grid, fixed, None, structure);
            let ss = sums_over(k, &self.structure_grid, structure, sscale, structure);
            sums.extend(sf.iter().zip(&ss).map(|(a, b)| a + b));
        }
        self.walls.wall_sum = sums;
    }
}

/// `sum_j s_j W(x - y_j)` over the candidates `j` of `grid` (built over `src`) of each `x` of
/// `targets`, `s_j` the mass scale (1 without `scale`); shared with the GPU backend, which computes the
/// fixed walls' part on the host once too.
pub(crate) fn sums_over<const D: usize>(
    k: &Kernel,
    grid: &CellGrid<D>,
    src: &[Vect<D>],
    scale: Option<&[Real]>,
    targets: &[Vect<D>],
) -> Vec<Real> {
    targets
        .par_iter()
        .map(|xi| {
            let mut sum = 0.0;
            grid.for_each_candidate(xi, |j| {
                let w = k.w((xi - src[j]).norm());
                sum += match scale {
                    Some(s) => w * s[j],
                    None => w,
                };
            });
            sum
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::DensityMethod;
    use crate::physics::params::FluidParams;
    use sph_core::lattice::{fill_box, Aabb};

    /// Summation density and neighbour lists by definition (every pair, in index order) against the
    /// pass, on a lattice with a clump of 700 particles packed within 0.4 h: the particles around the
    /// clump have more candidates than the buffer holds and take the plain loop, the others the
    /// branch-free filter. Both must give the neighbours within the support, self excluded, and
    /// `rho_i = m sum_j W_ij` to f32 round-off (the sums' orders differ).
    #[test]
    fn both_filter_paths_give_the_defined_density_and_neighbours() {
        let p = FluidParams {
            density: DensityMethod::Summation,
            ..crate::physics::params::testing::params_2d()
        };
        let bx = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.4, 0.4));
        let mut pts = fill_box(&bx, p.dx);
        let centre = Vect::<2>::new(0.2, 0.2);
        let mut rnd = crate::physics::params::testing::uniform(41);
        for _ in 0..700 {
            pts.push(centre + Vect::<2>::new(rnd(), rnd()) * (0.4 * p.h()));
        }
        let s = CpuFluid::new(p.clone(), pts, Vec::new(), bx.grown(0.05));
        let (k, pos) = (p.kernel, &s.fluid.pos);
        let s2 = k.support() * k.support();
        let mut crowded = 0;
        for i in 0..pos.len() {
            let mut candidates = 0;
            s.fluid_grid
                .for_each_candidate(&pos[i], |_| candidates += 1);
            crowded += usize::from(candidates > BUF);
            let mut want: Vec<u32> = Vec::new();
            let mut sum = 0.0f64;
            for (j, xj) in pos.iter().enumerate() {
                let r2 = (pos[i] - xj).norm_squared();
                if r2 < s2 {
                    sum += k.w(r2.sqrt()) as f64;
                    if j != i {
                        want.push(j as u32);
                    }
                }
            }
            let list = &s.lists[i / CHUNK];
            let (fluid, _) = list.ranges(i % CHUNK);
            let mut got = list.j[fluid].to_vec();
            got.sort_unstable();
            assert_eq!(got, want, "particle {i}: neighbours");
            let rho = (p.mass as f64) * sum;
            let err = (s.fluid.rho[i] as f64 - rho).abs() / rho;
            assert!(
                err < 1e-5,
                "particle {i}: rho {} against {rho} ({err:.1e})",
                s.fluid.rho[i]
            );
        }
        assert!(crowded > 10, "{crowded} particles take the plain loop");
        assert!(
            crowded < pos.len() / 2,
            "{crowded} of {} take the plain loop",
            pos.len()
        );
    }
}
