//! Tensor-product Lagrange elements on axis-aligned boxes: order 1 (Q4 in 2D, hex8 in 3D) and order 2
//! (Q9, hex27), with Gauss-Legendre rules of `order + 1` points per direction (full integration).
//!
//! Local nodes are numbered x fastest: node `l = i + (p+1) j + (p+1)^2 k` sits at the reference point
//! `(xi_i, xi_j, xi_k)`, `xi` equally spaced in [-1, 1].

/// 1D Lagrange basis of `order` (1 or 2) on equally spaced nodes in [-1, 1], at `xi`: values and
/// derivatives (`order + 1` of each; unused entries zero).
pub fn lagrange_1d(order: usize, xi: f64) -> ([f64; 3], [f64; 3]) {
    match order {
        1 => ([0.5 * (1.0 - xi), 0.5 * (1.0 + xi), 0.0], [-0.5, 0.5, 0.0]),
        _ => (
            [0.5 * xi * (xi - 1.0), 1.0 - xi * xi, 0.5 * xi * (xi + 1.0)],
            [xi - 0.5, -2.0 * xi, xi + 0.5],
        ),
    }
}

/// Gauss-Legendre points and weights on [-1, 1], `n` = 2 or 3.
pub fn gauss_1d(n: usize) -> (Vec<f64>, Vec<f64>) {
    match n {
        2 => {
            let a = 1.0 / 3f64.sqrt();
            (vec![-a, a], vec![1.0, 1.0])
        }
        _ => {
            let a = (0.6f64).sqrt();
            (vec![-a, 0.0, a], vec![5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0])
        }
    }
}

/// The reference element of one order and dimension.
#[derive(Clone, Debug)]
pub struct RefElement {
    /// 2 or 3.
    pub dim: usize,
    /// 1 or 2.
    pub order: usize,
    /// Nodes per element, `(order + 1)^dim`.
    pub nodes: usize,
    /// Gauss points: reference coordinates (z = 0 in 2D) and weights.
    pub gauss: Vec<([f64; 3], f64)>,
}

impl RefElement {
    /// The element of `order` in `dim` dimensions.
    pub fn new(dim: usize, order: usize) -> Self {
        let (pts, wts) = gauss_1d(order + 1);
        let n = pts.len();
        let count = n.pow(dim as u32);
        let gauss = (0..count)
            .map(|lin| {
                let mut xi = [0.0; 3];
                let mut w = 1.0;
                let mut rest = lin;
                for c in xi.iter_mut().take(dim) {
                    *c = pts[rest % n];
                    w *= wts[rest % n];
                    rest /= n;
                }
                (xi, w)
            })
            .collect();
        Self {
            dim,
            order,
            nodes: (order + 1).pow(dim as u32),
            gauss,
        }
    }

    /// Per-direction index of local node `l`.
    pub fn node_index(&self, l: usize) -> [usize; 3] {
        let m = self.order + 1;
        let mut idx = [0; 3];
        let mut rest = l;
        for c in idx.iter_mut().take(self.dim) {
            *c = rest % m;
            rest /= m;
        }
        idx
    }

    /// Shape function values at reference point `xi`, one per local node.
    pub fn shape(&self, xi: &[f64; 3]) -> Vec<f64> {
        let b: Vec<[f64; 3]> = (0..self.dim)
            .map(|d| lagrange_1d(self.order, xi[d]).0)
            .collect();
        (0..self.nodes)
            .map(|l| {
                let idx = self.node_index(l);
                (0..self.dim).map(|d| b[d][idx[d]]).product()
            })
            .collect()
    }

    /// Shape function gradients with respect to the reference coordinates at `xi`, one per local node.
    pub fn shape_grad(&self, xi: &[f64; 3]) -> Vec<[f64; 3]> {
        let bd: Vec<([f64; 3], [f64; 3])> = (0..self.dim)
            .map(|d| lagrange_1d(self.order, xi[d]))
            .collect();
        (0..self.nodes)
            .map(|l| {
                let idx = self.node_index(l);
                let mut g = [0.0; 3];
                for (a, ga) in g.iter_mut().enumerate().take(self.dim) {
                    *ga = (0..self.dim)
                        .map(|d| {
                            if d == a {
                                bd[d].1[idx[d]]
                            } else {
                                bd[d].0[idx[d]]
                            }
                        })
                        .product();
                }
                g
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Partition of unity and zero gradient sum at any point; a Gauss rule of n points integrates
    /// polynomials of degree 2n - 1 exactly (here x^4 with 3 points: 2/5).
    #[test]
    fn partition_of_unity_and_quadrature() {
        for dim in [2, 3] {
            for order in [1, 2] {
                let e = RefElement::new(dim, order);
                let xi = [0.3, -0.7, 0.1];
                let s: f64 = e.shape(&xi).iter().sum();
                assert!((s - 1.0).abs() < 1e-14);
                let gsum: f64 = e.shape_grad(&xi).iter().map(|g| g[0] + g[1] + g[2]).sum();
                assert!(gsum.abs() < 1e-13);
                let w: f64 = e.gauss.iter().map(|g| g.1).sum();
                assert!((w - 2f64.powi(dim as i32)).abs() < 1e-13);
            }
        }
        let (p, w) = gauss_1d(3);
        let q: f64 = p.iter().zip(&w).map(|(x, w)| w * x.powi(4)).sum();
        assert!((q - 0.4).abs() < 1e-14);
    }

    /// Lagrange property: node l's function is 1 at node l and 0 at the others.
    #[test]
    fn kronecker_at_nodes() {
        let e = RefElement::new(2, 2);
        for l in 0..e.nodes {
            let idx = e.node_index(l);
            let xi = [idx[0] as f64 - 1.0, idx[1] as f64 - 1.0, 0.0];
            let s = e.shape(&xi);
            for (m, v) in s.iter().enumerate() {
                assert!((v - if m == l { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }
}
