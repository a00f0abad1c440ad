//! Uniform cell lists built with a counting sort.
//!
//! The domain is cut into cubic cells of edge at least the kernel support; a particle's neighbours lie in
//! its own cell and the `3^d - 1` around it. Building is `O(N + cells)`: one pass to find each particle's
//! cell, a prefix sum over cell counts and one stable scatter. Particles outside the domain are clamped
//! into the edge cells, which keeps every true neighbour pair within one cell of each other (clamping
//! never increases the distance between two cell indices), so nothing is lost, only slower.
//!
//! Cells are numbered with x fastest, so the three cells `x-1..=x+1` of one row are contiguous in the
//! sorted order and a neighbour query visits `3^(d-1)` contiguous ranges.

use rayon::prelude::*;

use crate::filter::LANES;
use crate::{Real, Vect};

/// A cell list over a fixed box.
#[derive(Clone, Debug)]
pub struct CellGrid<const D: usize> {
    origin: Vect<D>,
    inv_cell: Real,
    /// Cells searched on each side of a particle's own (cell edge = radius / reach).
    reach: usize,
    dims: [usize; D],
    /// `cell_start[c]..cell_start[c + 1]` are the slots of cell `c` in [`CellGrid::sorted`].
    cell_start: Vec<u32>,
    /// Particle indices ordered by cell (stable within a cell), then [`LANES`] zeros (so that the
    /// vector filter of [`crate::filter::SortedView::filter`] may read a whole vector past a row's end).
    pub(crate) sorted: Vec<u32>,
    /// Cell of each particle, by particle index (scratch kept to avoid reallocating).
    cell_of: Vec<u32>,
    /// The next free slot of each cell during a build (scratch, as `cell_of`).
    next: Vec<u32>,
    /// With [`CellGrid::keep_positions`]: coordinate `d` of the particle in slot `k` of
    /// [`CellGrid::sorted`] at `positions[d][k]`, as [`CellGrid::build`] saw it (a row's candidates
    /// then lie contiguous in memory, which a distance loop reads without gathers).
    /// Padded as `sorted`.
    pub(crate) positions: Option<[Vec<Real>; D]>,
    /// With [`CellGrid::track_occupied`]: whether cell `c` has any particle within `reach` cells of
    /// it, i.e. whether a query from cell `c` has candidates at all.
    occupied: Option<Vec<bool>>,
}

impl<const D: usize> CellGrid<D> {
    /// A grid covering `[min, max]` for neighbours within `radius`, with cells of edge `radius`.
    pub fn new(min: Vect<D>, max: Vect<D>, radius: Real) -> Self {
        Self::with_reach(min, max, radius, 1)
    }

    /// As [`CellGrid::new`] with cells of edge `radius / reach`, searched `reach` cells to each side:
    /// `reach = 2` visits `(5/6)^d` of the volume `reach = 1` does, so fewer candidates are rejected,
    /// for more (shorter) ranges.
    pub fn with_reach(min: Vect<D>, max: Vect<D>, radius: Real, reach: usize) -> Self {
        let reach = reach.max(1);
        let cell_size = radius / reach as Real;
        let mut dims = [1usize; D];
        for (d, n) in dims.iter_mut().enumerate() {
            *n = (((max[d] - min[d]) / cell_size).ceil() as usize).max(1);
        }
        let ncells: usize = dims.iter().product();
        Self {
            origin: min,
            inv_cell: 1.0 / cell_size,
            reach,
            dims,
            cell_start: vec![0; ncells + 1],
            sorted: Vec::new(),
            cell_of: Vec::new(),
            next: Vec::new(),
            positions: None,
            occupied: None,
        }
    }

    /// From the next [`CellGrid::build`] on, marks the cells whose queries have candidates
    /// ([`CellGrid::has_candidates`]); the build then costs `(2 reach + 1)^d` per particle, so for
    /// grids of few particles (walls, a structure) queried from many.
    pub fn track_occupied(mut self) -> Self {
        self.occupied = Some(Vec::new());
        self
    }

    /// Whether [`CellGrid::for_each_candidate`] from `x` would find any particle (always `true`
    /// without [`CellGrid::track_occupied`]).
    #[inline(always)]
    pub fn has_candidates(&self, x: &Vect<D>) -> bool {
        match &self.occupied {
            Some(o) => o.get(self.cell_index(x)).copied().unwrap_or(true),
            None => true,
        }
    }

    /// From the next [`CellGrid::build`] on, keeps a copy of the positions in cell order
    /// ([`CellGrid::sorted_view`]).
    pub fn keep_positions(mut self) -> Self {
        self.positions = Some(std::array::from_fn(|_| Vec::new()));
        self
    }

    /// Lower corner of the grid (cell `(0, .., 0)` starts here).
    pub fn origin(&self) -> Vect<D> {
        self.origin
    }

    /// `1 / cell edge`, as [`CellGrid::cell_coords`] uses it.
    pub fn inv_cell(&self) -> Real {
        self.inv_cell
    }

    /// Cells searched on each side of a particle's own.
    pub fn reach(&self) -> usize {
        self.reach
    }

    /// Number of cells along each axis.
    pub fn dims(&self) -> [usize; D] {
        self.dims
    }

    /// Total number of cells.
    pub fn num_cells(&self) -> usize {
        self.cell_start.len() - 1
    }

    /// Integer cell coordinates of a point, clamped into the grid.
    #[inline(always)]
    pub fn cell_coords(&self, x: &Vect<D>) -> [usize; D] {
        let mut c = [0usize; D];
        for d in 0..D {
            // `as` truncates toward zero and saturates (NaN gives 0): every negative offset, which
            // `floor` would send below 0, lands in cell 0 as clamping wants anyway.
            let f = ((x[d] - self.origin[d]) * self.inv_cell) as usize;
            c[d] = f.min(self.dims[d] - 1);
        }
        c
    }

    /// Linear cell index of a point (x fastest).
    #[inline(always)]
    pub fn cell_index(&self, x: &Vect<D>) -> usize {
        self.linear(&self.cell_coords(x))
    }

    #[inline(always)]
    fn linear(&self, c: &[usize; D]) -> usize {
        let mut idx = 0;
        for d in (0..D).rev() {
            idx = idx * self.dims[d] + c[d];
        }
        idx
    }

    /// Rebuilds the lists for `positions` (counting sort, stable).
    pub fn build(&mut self, positions: &[Vect<D>]) {
        let n = positions.len();
        let mut cell_of = std::mem::take(&mut self.cell_of);
        cell_of.resize(n, 0);
        {
            let this = &*self;
            cell_of
                .par_iter_mut()
                .zip(positions.par_iter())
                .with_min_len(4096)
                .for_each(|(c, x)| *c = this.cell_index(x) as u32);
        }
        self.cell_of = cell_of;
        self.cell_start.fill(0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        // the running sum in a register (a sum carried through memory waited on each store)
        let mut run = 0u32;
        for s in self.cell_start.iter_mut() {
            run += *s;
            *s = run;
        }
        self.sorted.resize(n + LANES, 0);
        self.sorted[n..].fill(0);
        let cells = self.num_cells();
        self.next.clear();
        self.next.extend_from_slice(&self.cell_start[..cells]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.next[c as usize];
            self.sorted[*slot as usize] = i as u32;
            *slot += 1;
        }
        if let Some(mut occupied) = self.occupied.take() {
            occupied.clear();
            occupied.resize(self.num_cells(), false);
            for x in positions {
                // every cell whose block reaches this particle's: those of the block around it
                self.for_each_row_around(self.cell_coords(x), |first, last| {
                    occupied[first..=last].fill(true)
                });
            }
            self.occupied = Some(occupied);
        }
        if let Some(coords) = &mut self.positions {
            let sorted = &self.sorted;
            for (d, c) in coords.iter_mut().enumerate() {
                c.resize(n + LANES, 0.0);
                c[n..].fill(0.0);
                c[..n]
                    .par_iter_mut()
                    .zip(sorted[..n].par_iter())
                    .with_min_len(4096)
                    .for_each(|(c, &i)| *c = positions[i as usize][d]);
            }
        }
    }

    /// Particle indices in cell order: applying this permutation to the particle arrays makes every
    /// cell's particles contiguous in memory (see [`permute`]).
    pub fn sorted(&self) -> &[u32] {
        &self.sorted[..self.cell_of.len()]
    }

    /// Slots `cell_start[c]..cell_start[c+1]` of each cell in [`CellGrid::sorted`].
    pub fn cell_starts(&self) -> &[u32] {
        &self.cell_start
    }

    /// Marks the particle arrays as already in cell order (after [`permute`] was applied to all of
    /// them): `sorted` becomes the identity, cell ranges and the kept positions are unchanged.
    pub fn mark_reordered(&mut self) {
        let n = self.cell_of.len();
        for (k, s) in self.sorted[..n].iter_mut().enumerate() {
            *s = k as u32;
        }
    }

    /// Calls `f(j)` for every particle `j` in the cells around `x` (a superset of the particles within
    /// one cell edge of `x`; the caller tests the distance).
    #[inline(always)]
    pub fn for_each_candidate(&self, x: &Vect<D>, mut f: impl FnMut(usize)) {
        self.for_each_candidate_row(x, |row| {
            for &j in row {
                f(j as usize);
            }
        });
    }

    /// Calls `f(row)` for every row of cells around `x` (the cells along x of one y, or of one y and
    /// z, contiguous in [`CellGrid::sorted`]): the particles of [`CellGrid::for_each_candidate`], in
    /// the same order; a loop over a row's slice keeps its state in registers.
    #[inline(always)]
    pub fn for_each_candidate_row(&self, x: &Vect<D>, mut f: impl FnMut(&[u32])) {
        self.for_each_candidate_span(
            x,
            #[inline(always)]
            |start, end| f(&self.sorted[start..end]),
        );
    }

    /// Calls `f(start, end)` for every row of [`CellGrid::for_each_candidate_row`], in the same order:
    /// the row's slots `start..end` in [`CellGrid::sorted`] (and [`CellGrid::sorted_view`]).
    #[inline(always)]
    pub fn for_each_candidate_span(&self, x: &Vect<D>, mut f: impl FnMut(usize, usize)) {
        self.for_each_row_around(
            self.cell_coords(x),
            #[inline(always)]
            |first, last| {
                f(
                    self.cell_start[first] as usize,
                    self.cell_start[last + 1] as usize,
                )
            },
        );
    }

    /// Calls `f(first, last)` for every row of the block of cells within `reach` of cell `c` (the
    /// cells along x of one y, or of one y and z), y then z ascending: the linear indices of the row's
    /// first and last cell, x being the fastest, so the row is the cells `first..=last`.
    #[inline(always)]
    fn for_each_row_around(&self, c: [usize; D], mut f: impl FnMut(usize, usize)) {
        let reach = self.reach;
        let x0 = c[0].saturating_sub(reach);
        let x1 = (c[0] + reach).min(self.dims[0] - 1);
        let range = |d: usize| c[d].saturating_sub(reach)..=(c[d] + reach).min(self.dims[d] - 1);
        match D {
            1 => {
                let (first, last) = self.row_cells(c, x0, x1);
                f(first, last);
            }
            2 => {
                for y in range(1) {
                    let mut row = c;
                    row[1] = y;
                    let (first, last) = self.row_cells(row, x0, x1);
                    f(first, last);
                }
            }
            _ => {
                for z in range(2) {
                    for y in range(1) {
                        let mut row = c;
                        row[1] = y;
                        row[2] = z;
                        let (first, last) = self.row_cells(row, x0, x1);
                        f(first, last);
                    }
                }
            }
        }
    }

    /// Linear indices of the cells `x0` and `x1` of the row through cell `row` (a function, not a
    /// closure, so that it inlines into callers compiled for another instruction set).
    #[inline(always)]
    fn row_cells(&self, row: [usize; D], x0: usize, x1: usize) -> (usize, usize) {
        let mut lo = row;
        lo[0] = x0;
        let mut hi = row;
        hi[0] = x1;
        (self.linear(&lo), self.linear(&hi))
    }
}

/// Reorders `values` so that `values_new[k] = values_old[order[k]]`.
pub fn permute<T: Copy + Send + Sync>(values: &mut Vec<T>, order: &[u32]) {
    let out: Vec<T> = order.par_iter().map(|&i| values[i as usize]).collect();
    *values = out;
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// `n` points uniform in `[lo, hi)^D`, reproducible from `seed`.
    pub(crate) fn random_points<const D: usize>(
        n: usize,
        seed: u64,
        lo: f32,
        hi: f32,
    ) -> Vec<Vect<D>> {
        let mut s = seed;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..n)
            .map(|_| Vect::<D>::from_fn(|_, _| lo + (hi - lo) * rnd()))
            .collect()
    }

    fn check_against_brute_force<const D: usize>(seed: u64, reach: usize) {
        // Points spill outside the grid box on purpose: clamping must not lose pairs.
        let pts = random_points::<D>(1500, seed, -0.2, 1.2);
        let radius = 0.07;
        let mut grid =
            CellGrid::<D>::with_reach(Vect::<D>::zeros(), Vect::<D>::repeat(1.0), radius, reach);
        grid.build(&pts);
        for (i, xi) in pts.iter().enumerate() {
            let mut found = Vec::new();
            grid.for_each_candidate(xi, |j| {
                if (xi - pts[j]).norm() < radius {
                    found.push(j);
                }
            });
            found.sort();
            let brute: Vec<usize> = (0..pts.len())
                .filter(|&j| (xi - pts[j]).norm() < radius)
                .collect();
            assert_eq!(found, brute, "particle {i}");
        }
    }

    /// Cell-list neighbours equal brute force on random particles, 2D and 3D.
    #[test]
    fn neighbours_equal_brute_force() {
        for reach in [1, 2] {
            check_against_brute_force::<2>(1, reach);
            check_against_brute_force::<3>(2, reach);
        }
    }

    /// The occupied-cell marks say exactly whether a query has candidates, in 2D and 3D, for queries
    /// inside and outside the grid, from a grid whose few particles leave most cells without any.
    #[test]
    fn occupied_cells_tell_which_queries_have_candidates() {
        fn check<const D: usize>(seed: u64) {
            let pts = random_points::<D>(40, seed, -0.1, 1.1);
            let queries = random_points::<D>(4000, seed + 1, -0.2, 1.2);
            let mut grid =
                CellGrid::<D>::with_reach(Vect::<D>::zeros(), Vect::<D>::repeat(1.0), 0.07, 2)
                    .track_occupied();
            grid.build(&pts);
            let (mut with, mut without) = (0, 0);
            for q in &queries {
                let mut any = false;
                grid.for_each_candidate(q, |_| any = true);
                assert_eq!(grid.has_candidates(q), any, "query {q:?}");
                if any {
                    with += 1;
                } else {
                    without += 1;
                }
            }
            assert!(
                with > 100 && without > 100,
                "{with} with, {without} without"
            );
        }
        check::<2>(11);
        check::<3>(12);
    }

    /// After a reorder the sorted order is the identity and queries give the same sets.
    #[test]
    fn reorder_keeps_neighbour_sets() {
        let mut pts = random_points::<2>(800, 7, 0.0, 1.0);
        let mut grid = CellGrid::<2>::new(Vect::<2>::zeros(), Vect::<2>::repeat(1.0), 0.1);
        grid.build(&pts);
        let order = grid.sorted().to_vec();
        let before: Vec<usize> = {
            let mut v = Vec::new();
            grid.for_each_candidate(&pts[0], |j| {
                v.push(order.iter().position(|&o| o as usize == j).unwrap())
            });
            v.sort();
            v
        };
        let first = pts[0];
        permute(&mut pts, &order);
        grid.build(&pts);
        assert!(grid
            .sorted()
            .iter()
            .enumerate()
            .all(|(k, &s)| k == s as usize));
        let mut after = Vec::new();
        grid.for_each_candidate(&first, |j| after.push(j));
        after.sort();
        assert_eq!(before, after);
    }
}
