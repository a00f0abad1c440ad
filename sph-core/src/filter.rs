//! The neighbour search's candidate filter: of the particles in a row of cells, those within the
//! support, in the row's order, with their squared distances.
//!
//! Half of a cell list's candidates lie outside the support, so the filter is the search's cost. It
//! reads the grid's copy of the positions in cell order ([`CellGrid::keep_positions`]), where a row's
//! candidates lie contiguous: no gather through the particle indices. On x86-64-v3 it takes eight
//! candidates at a time: their squared distances in one vector, the test as a lane mask, and the
//! kept lanes packed to the front by a permutation looked up from the mask (AVX2 has no compress
//! instruction), stored whole; the count advances by the mask's population. Elsewhere, a scalar loop
//! that writes every candidate and advances the count by the test (no branch to mispredict).
//!
//! **Both give the same lists and the same bits** as `(x - pos[j]).norm_squared() < s2` over the row:
//! the squared distance is `(e_x e_x + e_y e_y) + e_z e_z` in both, lane by lane (no fused
//! multiply-add), and packing keeps the order.

use crate::grid::CellGrid;
use crate::isa::Simd;
use crate::{Real, Vect};

/// Candidates the vector filter takes at a time: the grid pads its sorted arrays by as many, and an
/// output buffer needs that much room past its last candidate.
pub const LANES: usize = 8;

/// For each mask of eight lanes, the lanes it keeps, in order, then zeros.
static PACK: [[u32; LANES]; 256] = pack_table();

const fn pack_table() -> [[u32; LANES]; 256] {
    let mut t = [[0u32; LANES]; 256];
    let mut m = 0;
    while m < 256 {
        let (mut lane, mut k) = (0, 0);
        while lane < LANES {
            if m & (1 << lane) != 0 {
                t[m][k] = lane as u32;
                k += 1;
            }
            lane += 1;
        }
        m += 1;
    }
    t
}

/// The grid's particles in cell order, with their positions as its last build saw them
/// ([`CellGrid::sorted_view`]).
#[derive(Clone, Copy)]
pub struct SortedView<'a, const D: usize> {
    ids: &'a [u32],
    coords: &'a [Vec<Real>; D],
}

impl<const D: usize> CellGrid<D> {
    /// The particles in cell order with their kept positions (`None` without
    /// [`CellGrid::keep_positions`]); the slots are those of [`CellGrid::for_each_candidate_span`].
    pub fn sorted_view(&self) -> Option<SortedView<'_, D>> {
        self.positions.as_ref().map(|coords| SortedView {
            ids: &self.sorted,
            coords,
        })
    }
}

impl<const D: usize> SortedView<'_, D> {
    /// Appends to `out_j` and `out_r2`, from slot `n`, every particle of slots `lo..hi` whose squared
    /// distance to `x` is below `s2`, except particle `skip`, with that squared distance; returns the
    /// new count. `out_j` and `out_r2` need room for `n + (hi - lo) + LANES` values (slots past the
    /// count are overwritten freely).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn filter(
        &self,
        simd: Simd,
        x: &Vect<D>,
        (lo, hi): (usize, usize),
        s2: Real,
        skip: usize,
        out_j: &mut [u32],
        out_r2: &mut [Real],
        n: usize,
    ) -> usize {
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = simd.v3 {
            return self.filter_v3(v3, x, (lo, hi), s2, skip, out_j, out_r2, n);
        }
        let _ = simd;
        self.filter_scalar(x, (lo, hi), s2, skip, out_j, out_r2, n)
    }

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn filter_scalar(
        &self,
        x: &Vect<D>,
        (lo, hi): (usize, usize),
        s2: Real,
        skip: usize,
        out_j: &mut [u32],
        out_r2: &mut [Real],
        n: usize,
    ) -> usize {
        let x = *x;
        let mut m = n;
        for k in lo..hi {
            let e = x[0] - self.coords[0][k];
            let mut r2 = e * e;
            for d in 1..D {
                let e = x[d] - self.coords[d][k];
                r2 += e * e;
            }
            let j = self.ids[k];
            out_j[m] = j;
            out_r2[m] = r2;
            m += usize::from(r2 < s2 && j as usize != skip);
        }
        m
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn filter_v3(
        &self,
        v3: pulp::x86::V3,
        x: &Vect<D>,
        (lo, hi): (usize, usize),
        s2: Real,
        skip: usize,
        out_j: &mut [u32],
        out_r2: &mut [Real],
        n: usize,
    ) -> usize {
        use core::arch::x86_64::{__m256, __m256i, _CMP_LT_OQ};
        let (avx, avx2) = (v3.avx, v3.avx2);
        let load = |s: &[Real], k: usize| -> __m256 {
            let a: [Real; LANES] = s[k..k + LANES].try_into().unwrap_or([0.0; LANES]);
            pulp::cast(a)
        };
        let xs: [__m256; D] = std::array::from_fn(|d| avx._mm256_set1_ps(x[d]));
        let s2v = avx._mm256_set1_ps(s2);
        // an index no particle has when `skip` is none of them (the ids are u32)
        let skipv = avx._mm256_set1_epi32(u32::try_from(skip).unwrap_or(u32::MAX) as i32);
        let lane = avx._mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let mut m = n;
        let mut k = lo;
        while k < hi {
            let e = avx._mm256_sub_ps(xs[0], load(&self.coords[0], k));
            let mut r2 = avx._mm256_mul_ps(e, e);
            for d in 1..D {
                let e = avx._mm256_sub_ps(xs[d], load(&self.coords[d], k));
                r2 = avx._mm256_add_ps(r2, avx._mm256_mul_ps(e, e));
            }
            let ids: [u32; LANES] = self.ids[k..k + LANES].try_into().unwrap_or([0; LANES]);
            let ids: __m256i = pulp::cast(ids);
            let inside = avx._mm256_castps_si256(avx._mm256_cmp_ps::<_CMP_LT_OQ>(r2, s2v));
            let left = avx._mm256_set1_epi32((hi - k) as i32);
            let in_row = avx2._mm256_cmpgt_epi32(left, lane);
            let is_self = avx2._mm256_cmpeq_epi32(ids, skipv);
            let keep = avx2._mm256_andnot_si256(is_self, avx2._mm256_and_si256(inside, in_row));
            let mask = avx._mm256_movemask_ps(avx._mm256_castsi256_ps(keep)) as usize & 0xff;
            let perm: __m256i = pulp::cast(PACK[mask]);
            let j: [u32; LANES] = pulp::cast(avx2._mm256_permutevar8x32_epi32(ids, perm));
            let r: [Real; LANES] = pulp::cast(avx2._mm256_permutevar8x32_ps(r2, perm));
            out_j[m..m + LANES].copy_from_slice(&j);
            out_r2[m..m + LANES].copy_from_slice(&r);
            m += mask.count_ones() as usize;
            k += LANES;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On random points, in 2D and 3D, with and without a particle to skip: every span's filter gives
    /// the candidates of the row within the radius, in the row's order, with `norm_squared` to the
    /// bit, on both paths (the vector one where the processor has it).
    #[test]
    fn filter_gives_the_row_candidates_within_the_radius_on_both_paths() {
        fn check<const D: usize>(seed: u64) {
            let pts = crate::grid::tests::random_points::<D>(3000, seed, -0.05, 1.05);
            let radius = 0.08;
            let mut grid =
                CellGrid::<D>::with_reach(Vect::<D>::zeros(), Vect::<D>::repeat(1.0), radius, 2)
                    .keep_positions();
            grid.build(&pts);
            let view = grid.sorted_view().expect("positions kept");
            let s2 = radius * radius;
            let simd = crate::isa::fast_with(|simd| simd);
            for (i, xi) in pts.iter().enumerate().step_by(7) {
                let skip = if i % 2 == 0 { i } else { usize::MAX };
                grid.for_each_candidate_span(xi, |lo, hi| {
                    let mut want = Vec::new();
                    for &j in &grid.sorted()[lo..hi] {
                        let r2 = (xi - pts[j as usize]).norm_squared();
                        if r2 < s2 && j as usize != skip {
                            want.push((j, r2.to_bits()));
                        }
                    }
                    for path in [simd, Simd::baseline()] {
                        let mut oj = vec![0u32; hi - lo + LANES];
                        let mut or = vec![0.0; hi - lo + LANES];
                        let m = crate::isa::fast(|| {
                            view.filter(path, xi, (lo, hi), s2, skip, &mut oj, &mut or, 0)
                        });
                        let got: Vec<(u32, u32)> = oj[..m]
                            .iter()
                            .zip(&or[..m])
                            .map(|(&j, r)| (j, r.to_bits()))
                            .collect();
                        assert_eq!(got, want, "point {i}, span {lo}..{hi}, {path:?}");
                    }
                });
            }
        }
        check::<2>(3);
        check::<3>(4);
    }
}
