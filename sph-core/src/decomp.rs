//! Domain decomposition by recursive coordinate bisection (Berger & Bokhari 1987): the particles'
//! region is cut by axis-aligned planes, each across the longest side of what the part holds, at the
//! weighted median that gives each side its share of the ranks, until every rank has a part. The cuts
//! form a tree, so a position's owner is a walk from the root and the ranks within a distance of a
//! position (the ranks a particle is a halo particle of) are the branches the distance reaches.
//!
//! This is the decomposition `scripts/halo_model.py` models for the fluid on MPI ranks (issue 26,
//! `docs/benchmarks.md`): balanced on the work (fluid particles and the walls near them, as weights),
//! boxes that follow the water instead of slabs of the tank.

use std::fmt;

use crate::{Real, Vect};

/// Why a set of positions cannot be split.
#[derive(Clone, Debug, PartialEq)]
pub enum DecompError {
    /// No ranks asked for.
    NoRanks,
    /// Fewer positions than ranks: every rank needs at least one.
    TooFewPoints {
        /// Positions given.
        points: usize,
        /// Ranks asked for.
        ranks: usize,
    },
    /// A coordinate or weight is NaN or infinite, or a weight negative.
    BadValue {
        /// The position's index.
        index: usize,
    },
    /// The weights and the positions differ in number.
    WeightCount {
        /// Weights given.
        weights: usize,
        /// Positions given.
        points: usize,
    },
    /// A part to be split has too many particles at one position for every rank to get one.
    Coincident {
        /// Positions in the part.
        points: usize,
        /// Ranks the part was to be split among.
        ranks: usize,
    },
}

impl fmt::Display for DecompError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoRanks => write!(f, "the decomposition needs at least one rank"),
            Self::TooFewPoints { points, ranks } => write!(
                f,
                "{points} particles cannot be split among {ranks} ranks (each needs one at least)"
            ),
            Self::BadValue { index } => write!(
                f,
                "particle {index}: a coordinate or its weight is not finite (or the weight is negative)"
            ),
            Self::WeightCount { weights, points } => {
                write!(f, "{weights} weights for {points} particles")
            }
            Self::Coincident { points, ranks } => write!(
                f,
                "{points} particles cannot be split among {ranks} ranks: too many of them share one position"
            ),
        }
    }
}

impl std::error::Error for DecompError {}

#[derive(Clone, Copy, Debug)]
enum Node {
    Leaf(u32),
    /// Positions with `x[axis] < at` go to `low`, the others to `high` (node indices).
    Cut {
        axis: u8,
        at: Real,
        low: u32,
        high: u32,
    },
}

/// The cuts of a decomposition into `ranks` parts.
#[derive(Clone, Debug)]
pub struct Decomposition<const D: usize> {
    nodes: Vec<Node>,
    ranks: usize,
}

impl<const D: usize> Decomposition<D> {
    /// Splits `points` among `ranks` ranks, each point weighing its `weights` entry (1 without). Each
    /// rank's weight is its share to within one point's weight per level of the tree (ceil(log2
    /// ranks) levels). The cuts are a function of the positions and weights alone (ties in a
    /// coordinate broken by index), so every rank computing them from the same data gets the same.
    pub fn new(
        points: &[Vect<D>],
        weights: Option<&[Real]>,
        ranks: usize,
    ) -> Result<Self, DecompError> {
        if ranks == 0 {
            return Err(DecompError::NoRanks);
        }
        if let Some(w) = weights {
            if w.len() != points.len() {
                return Err(DecompError::WeightCount {
                    weights: w.len(),
                    points: points.len(),
                });
            }
        }
        if points.len() < ranks {
            return Err(DecompError::TooFewPoints {
                points: points.len(),
                ranks,
            });
        }
        let weight = |i: usize| weights.map_or(1.0, |w| w[i] as f64);
        for (i, x) in points.iter().enumerate() {
            let w = weight(i);
            if !x.iter().all(|c| c.is_finite()) || !w.is_finite() || w < 0.0 {
                return Err(DecompError::BadValue { index: i });
            }
        }
        let mut this = Self {
            nodes: Vec::with_capacity(2 * ranks),
            ranks,
        };
        let mut idx: Vec<u32> = (0..points.len() as u32).collect();
        this.split(points, &weight, &mut idx, 0, ranks)?;
        Ok(this)
    }

    /// Appends the subtree of `idx` (ranks `first..first + ranks`) and returns its node index.
    fn split(
        &mut self,
        points: &[Vect<D>],
        weight: &impl Fn(usize) -> f64,
        idx: &mut [u32],
        first: usize,
        ranks: usize,
    ) -> Result<u32, DecompError> {
        let me = self.nodes.len() as u32;
        if ranks == 1 {
            self.nodes.push(Node::Leaf(first as u32));
            return Ok(me);
        }
        // the longest side of what the part holds (the next longest where no cut on it leaves each
        // side a particle per rank: many particles in one plane)
        let (mut lo, mut hi) = (points[idx[0] as usize], points[idx[0] as usize]);
        for &i in idx.iter() {
            lo = lo.inf(&points[i as usize]);
            hi = hi.sup(&points[i as usize]);
        }
        let mut axes: Vec<usize> = (0..D).filter(|&a| hi[a] > lo[a]).collect();
        axes.sort_by(|&a, &b| (hi[b] - lo[b]).total_cmp(&(hi[a] - lo[a])).then(a.cmp(&b)));
        let left = ranks / 2;
        let (kmin, kmax) = (left, idx.len() - (ranks - left));
        let total: f64 = idx.iter().map(|&i| weight(i as usize)).sum();
        let target = total * left as f64 / ranks as f64;
        let mut cut = None;
        for axis in axes {
            idx.sort_unstable_by(|&a, &b| {
                points[a as usize][axis]
                    .total_cmp(&points[b as usize][axis])
                    .then(a.cmp(&b))
            });
            // the first k whose low side reaches the target, each side keeping a particle per rank
            let mut k = kmin;
            let mut below: f64 = idx[..k].iter().map(|&i| weight(i as usize)).sum();
            while k < kmax && below < target {
                below += weight(idx[k] as usize);
                k += 1;
            }
            // the cut lies between two distinct coordinates: k moves to the nearest place where the
            // coordinate changes (particles on a cut belong to its high side)
            let c = |k: usize| points[idx[k] as usize][axis];
            let best = (kmin.max(1)..=kmax)
                .filter(|&m| c(m - 1) < c(m))
                .min_by_key(|&m| m.abs_diff(k));
            if let Some(k) = best {
                let at = 0.5 * (c(k - 1) + c(k));
                // the midpoint of two adjacent floats may round onto the lower one
                let at = if at > c(k - 1) { at } else { c(k) };
                cut = Some((axis, k, at));
                break;
            }
        }
        let (axis, k, at) = cut.ok_or(DecompError::Coincident {
            points: idx.len(),
            ranks,
        })?;
        self.nodes.push(Node::Leaf(0)); // replaced below
        let (low_idx, high_idx) = idx.split_at_mut(k);
        let low = self.split(points, weight, low_idx, first, left)?;
        let high = self.split(points, weight, high_idx, first + left, ranks - left)?;
        self.nodes[me as usize] = Node::Cut {
            axis: axis as u8,
            at,
            low,
            high,
        };
        Ok(me)
    }

    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.ranks
    }

    /// The rank owning position `x` (any position: the cuts cover all space).
    pub fn owner(&self, x: &Vect<D>) -> usize {
        let mut n = 0;
        loop {
            match self.nodes[n] {
                Node::Leaf(r) => return r as usize,
                Node::Cut {
                    axis,
                    at,
                    low,
                    high,
                } => n = if x[axis as usize] < at { low } else { high } as usize,
            }
        }
    }

    /// Calls `f` for every rank other than `x`'s owner whose part comes within `radius` of `x` along
    /// every axis (a cube around `x`): the ranks that need a particle at `x` as a halo particle when
    /// `radius` is the kernel support.
    pub fn halo_ranks(&self, x: &Vect<D>, radius: Real, mut f: impl FnMut(usize)) {
        let own = self.owner(x);
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            match self.nodes[stack[top] as usize] {
                Node::Leaf(r) => {
                    if r as usize != own {
                        f(r as usize)
                    }
                }
                Node::Cut {
                    axis,
                    at,
                    low,
                    high,
                } => {
                    let c = x[axis as usize];
                    if c - radius < at {
                        stack[top] = low;
                        top += 1;
                    }
                    if c + radius >= at {
                        stack[top] = high;
                        top += 1;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic cloud: `n` points in the unit square (cube), clustered toward one corner so the
    /// cuts are uneven (a water column in a tank).
    fn cloud<const D: usize>(n: usize) -> Vec<Vect<D>> {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as Real / (1u64 << 24) as Real
        };
        (0..n)
            .map(|_| Vect::<D>::from_fn(|d, _| next().powi(if d == 0 { 2 } else { 1 })))
            .collect()
    }

    fn depth(ranks: usize) -> usize {
        (usize::BITS - (ranks - 1).leading_zeros()) as usize
    }

    /// Every rank holds its share of the points to within one point per level of the tree.
    #[test]
    fn parts_are_balanced() {
        let pts = cloud::<3>(10_000);
        for ranks in [1, 2, 3, 5, 8, 16, 17] {
            let d = Decomposition::new(&pts, None, ranks).unwrap();
            let mut count = vec![0usize; ranks];
            for x in &pts {
                count[d.owner(x)] += 1;
            }
            let share = pts.len() as f64 / ranks as f64;
            for (r, &c) in count.iter().enumerate() {
                assert!(
                    (c as f64 - share).abs() <= depth(ranks) as f64 + 1.0,
                    "{ranks} ranks: rank {r} holds {c} of {share}"
                );
            }
        }
    }

    /// With weights (walls at a quarter of a fluid particle's work), the weight is balanced.
    #[test]
    fn weights_are_balanced() {
        let pts = cloud::<2>(6_000);
        let w: Vec<Real> = (0..pts.len())
            .map(|i| if i % 3 == 0 { 0.25 } else { 1.0 })
            .collect();
        let ranks = 6;
        let d = Decomposition::new(&pts, Some(&w), ranks).unwrap();
        let mut sum = vec![0.0f64; ranks];
        for (x, &wi) in pts.iter().zip(&w) {
            sum[d.owner(x)] += wi as f64;
        }
        let share = sum.iter().sum::<f64>() / ranks as f64;
        for s in sum {
            assert!(
                (s - share).abs() <= depth(ranks) as f64 + 1.0,
                "{s} of {share}"
            );
        }
    }

    /// No neighbour pair is lost across ranks: for every two points within `radius` of each other
    /// (along every axis) with different owners, each one's owner is among the other's halo ranks.
    #[test]
    fn halos_hold_every_neighbour_of_another_rank() {
        let pts = cloud::<3>(1_500);
        let radius = 0.06;
        let d = Decomposition::new(&pts, None, 7).unwrap();
        let mut pairs = 0;
        for (i, a) in pts.iter().enumerate() {
            let mut to = Vec::new();
            d.halo_ranks(a, radius, |r| to.push(r));
            assert!(
                !to.contains(&d.owner(a)),
                "a point is no halo of its own rank"
            );
            for b in &pts[..i] {
                if (a - b).amax() < radius && d.owner(a) != d.owner(b) {
                    pairs += 1;
                    assert!(to.contains(&d.owner(b)), "{a:?} not sent to {}", d.owner(b));
                }
            }
        }
        assert!(pairs > 100, "the test crosses ranks ({pairs} pairs)");
    }

    /// The same data give the same cuts (each rank computes them itself).
    #[test]
    fn the_same_data_give_the_same_owners() {
        let pts = cloud::<2>(3_000);
        let (a, b) = (
            Decomposition::new(&pts, None, 5).unwrap(),
            Decomposition::new(&pts, None, 5).unwrap(),
        );
        assert!(pts.iter().all(|x| a.owner(x) == b.owner(x)));
    }

    #[test]
    fn bad_input_is_an_error() {
        let pts = cloud::<2>(10);
        assert_eq!(
            Decomposition::new(&pts, None, 0).unwrap_err(),
            DecompError::NoRanks
        );
        assert_eq!(
            Decomposition::new(&pts, None, 11).unwrap_err(),
            DecompError::TooFewPoints {
                points: 10,
                ranks: 11
            }
        );
        let mut bad = pts.clone();
        bad[4][1] = Real::NAN;
        assert_eq!(
            Decomposition::new(&bad, None, 2).unwrap_err(),
            DecompError::BadValue { index: 4 }
        );
        assert_eq!(
            Decomposition::new(&pts, Some(&[1.0; 3]), 2).unwrap_err(),
            DecompError::WeightCount {
                weights: 3,
                points: 10
            }
        );
        // distinct particles, three in one plane across the longest side: cut along another side
        let plane =
            [(0.0, 0.0), (0.0, 1.0), (0.0, 2.0), (3.0, 0.0)].map(|(x, y)| Vect::<2>::new(x, y));
        let d = Decomposition::new(&plane, None, 4).unwrap();
        let mut owners: Vec<usize> = plane.iter().map(|x| d.owner(x)).collect();
        owners.sort();
        assert_eq!(owners, [0, 1, 2, 3]);
        let same = vec![Vect::<2>::new(0.5, 0.5); 4];
        assert!(matches!(
            Decomposition::new(&same, None, 2).unwrap_err(),
            DecompError::Coincident { .. }
        ));
        // a message names what is wrong
        let e = Decomposition::new(&pts, None, 11).unwrap_err().to_string();
        assert!(e.contains("10 particles") && e.contains("11 ranks"), "{e}");
    }
}
