//! Which points of a solid the fluid sees: only those near the body's surface matter to the fluid. A
//! lattice point is exchanged when the reference configuration has fewer points within `radius` of it
//! than a full lattice of the same spacing would (so there is a surface within `radius`). The solids take
//! `radius` as twice the kernel support at the interface spacing (`2 * 2 h`), which covers the fluid's
//! support whenever the fluid's smoothing length is at most twice the solid's: with one `h_factor` for
//! both, up to a spacing ratio fluid/solid of 2 (a thinner body, such as the rubber gate, has every
//! point on the interface anyway). Interface points are listed by stable id (their index in the
//! lattice), in increasing order.

use std::collections::HashMap;

use nalgebra::Vector3;

/// Stable ids (particle indices) of the particles within `radius` of the body's surface, ascending.
pub fn surface_particles(x0: &[Vector3<f64>], dim: usize, dx: f64, radius: f64) -> Vec<u32> {
    let r = radius * (1.0 - 1e-9);
    let key = |x: &Vector3<f64>| -> [i64; 3] {
        let mut k = [0i64; 3];
        for d in 0..dim {
            k[d] = (x[d] / r).floor() as i64;
        }
        k
    };
    let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, x) in x0.iter().enumerate() {
        cells.entry(key(x)).or_default().push(i as u32);
    }
    // neighbours of a lattice point in a full lattice
    let reach = (r / dx).ceil() as i64;
    let span = |d: usize| if d < dim { -reach..=reach } else { 0..=0 };
    let mut full = 0usize;
    for a in span(0) {
        for b in span(1) {
            for c in span(2) {
                let off = Vector3::new(a as f64, b as f64, c as f64) * dx;
                if (a, b, c) != (0, 0, 0) && off.norm() < r {
                    full += 1;
                }
            }
        }
    }
    let mut out = Vec::new();
    for (i, x) in x0.iter().enumerate() {
        let k = key(x);
        let mut count = 0usize;
        for a in -1..=1i64 {
            for b in -1..=1i64 {
                for c in -1..=1i64 {
                    if (dim < 3 && c != 0) || (dim < 2 && b != 0) {
                        continue;
                    }
                    if let Some(list) = cells.get(&[k[0] + a, k[1] + b, k[2] + c]) {
                        count += list
                            .iter()
                            .filter(|&&j| j as usize != i && (x0[j as usize] - x).norm() < r)
                            .count();
                    }
                }
            }
        }
        if count < full {
            out.push(i as u32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In a 10 x 10 block with a radius of 2.6 spacings, a particle in row r (from an edge) misses the
    /// outside site at (r + 1) dx, so rows and columns 0 and 1 on each side are the surface band:
    /// 100 - 6 x 6 interior ones = 64.
    #[test]
    fn surface_of_a_square() {
        let dx = 0.01;
        let x0: Vec<Vector3<f64>> = (0..100)
            .map(|k| Vector3::new((k % 10) as f64 * dx, (k / 10) as f64 * dx, 0.0))
            .collect();
        let ids = surface_particles(&x0, 2, dx, 2.6 * dx);
        assert_eq!(ids.len(), 100 - 36);
        // the centre (4,4) is interior, a corner is on the surface
        assert!(!ids.contains(&44));
        assert!(ids.contains(&0));
    }
}
