//! Structured meshes of the case's blocks: each block side is split into equal elements, the nodes of
//! blocks that touch are shared (merged by position), and nodes inside a clamp box are fixed. Blocks are
//! first cut along the planes of the clamp boxes' faces that cross them ([`split_at_clamps`]), so that a
//! mesh line lies on every clamp edge and the clamp holds exactly the region the case gives.

use std::collections::HashMap;

use nalgebra::Vector3;

use crate::element::RefElement;

/// One element: its nodes in the reference element's local order, and its geometry: an axis-aligned
/// box (a structured mesh's), or mapped from its nodes (isoparametric: a mesh read from a file).
#[derive(Clone, Debug)]
pub struct Element {
    /// Global node indices, local order (x fastest).
    pub nodes: Vec<u32>,
    /// Lower corner, m (a mapped element: of its nodes' bounding box).
    pub min: Vector3<f64>,
    /// Side lengths, m (z = 1 in 2D); a mapped element: its shortest corner-to-corner edge in every
    /// component (the length scale of tolerances).
    pub size: Vector3<f64>,
    /// Isoparametric (geometry from the nodes) rather than an axis-aligned box.
    pub mapped: bool,
    /// A mapped element's Gmsh tag (for messages); 0 otherwise.
    pub tag: u64,
}

/// A block's element grid, for locating points.
#[derive(Clone, Debug)]
struct BlockGrid {
    min: Vector3<f64>,
    max: Vector3<f64>,
    n: [usize; 3],
    first: usize,
}

/// The mesh.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// 2 or 3.
    pub dim: usize,
    /// The reference element.
    pub re: RefElement,
    /// Reference node positions (z = 0 in 2D).
    pub nodes: Vec<Vector3<f64>>,
    /// Elements.
    pub elements: Vec<Element>,
    /// Fixed (clamped) nodes.
    pub fixed: Vec<bool>,
    blocks: Vec<BlockGrid>,
    /// A mesh from a file: its elements binned by bounding box, for locating points.
    bins: Option<Bins>,
}

/// Elements binned on a uniform grid by their bounding boxes.
#[derive(Clone, Debug)]
struct Bins {
    lo: Vector3<f64>,
    cell: f64,
    n: [usize; 3],
    /// Elements whose (slightly grown) box overlaps each cell.
    cells: Vec<Vec<u32>>,
    /// Each element's box `(min, max)`, grown by a tolerance.
    boxes: Vec<(Vector3<f64>, Vector3<f64>)>,
}

/// A block cut from a case's block: lower and upper corners, and the index of the case's block.
pub type Piece = (Vector3<f64>, Vector3<f64>, usize);

/// Cuts each of `blocks` along every plane of a clamp box's face that crosses its interior (by more
/// than `tol`) where the clamp box overlaps it, so that a mesh line lies on the clamp's edge. Pieces of
/// one block meet with equal sides, so their meshes conform.
pub fn split_at_clamps(
    dim: usize,
    blocks: &[(Vector3<f64>, Vector3<f64>)],
    clamps: &[(Vector3<f64>, Vector3<f64>)],
    tol: f64,
) -> Vec<Piece> {
    let mut out = Vec::new();
    for (b, (lo, hi)) in blocks.iter().enumerate() {
        let overlaps = |a: &Vector3<f64>, c: &Vector3<f64>| {
            (0..dim).all(|d| a[d] <= hi[d] + tol && c[d] >= lo[d] - tol)
        };
        // cut positions per direction, the block's own ends included
        let cuts: Vec<Vec<f64>> = (0..3)
            .map(|d| {
                let mut c = vec![lo[d], hi[d]];
                if d < dim {
                    for (a, z) in clamps.iter().filter(|(a, z)| overlaps(a, z)) {
                        for x in [a[d], z[d]] {
                            if x > lo[d] + tol && x < hi[d] - tol {
                                c.push(x);
                            }
                        }
                    }
                }
                if d < dim {
                    c.sort_by(f64::total_cmp);
                    c.dedup_by(|x, y| (*x - *y).abs() <= tol);
                }
                c
            })
            .collect();
        for k in 0..cuts[2].len() - 1 {
            for j in 0..cuts[1].len() - 1 {
                for i in 0..cuts[0].len() - 1 {
                    let a = Vector3::new(cuts[0][i], cuts[1][j], cuts[2][k]);
                    let z = Vector3::new(cuts[0][i + 1], cuts[1][j + 1], cuts[2][k + 1]);
                    out.push((a, z, b));
                }
            }
        }
    }
    out
}

/// Elements along a side of length `len` for target size `h`: `round(len / h)`, at least 1.
pub fn divisions(len: f64, h: f64) -> usize {
    ((len / h).round() as usize).max(1)
}

impl Mesh {
    /// Meshes `blocks` (lower, upper corners; z ignored in 2D) with elements of about `h` and order
    /// `order`, and fixes the nodes inside any of `clamps` (boundary included).
    pub fn build(
        dim: usize,
        order: usize,
        h: f64,
        blocks: &[(Vector3<f64>, Vector3<f64>)],
        clamps: &[(Vector3<f64>, Vector3<f64>)],
    ) -> Self {
        let re = RefElement::new(dim, order);
        let mut nodes: Vec<Vector3<f64>> = Vec::new();
        let mut index: HashMap<[i64; 3], u32> = HashMap::new();
        let mut elements = Vec::new();
        let mut grids = Vec::new();
        let smallest = blocks
            .iter()
            .flat_map(|(a, b)| {
                (0..dim).map(move |d| (b[d] - a[d]) / divisions(b[d] - a[d], h) as f64)
            })
            .fold(f64::INFINITY, f64::min);
        let q = 1e-6 * smallest / order as f64;
        let key = |x: &Vector3<f64>| {
            [
                (x[0] / q).round() as i64,
                (x[1] / q).round() as i64,
                (x[2] / q).round() as i64,
            ]
        };
        for (lo, hi) in blocks {
            let mut n = [1usize; 3];
            let mut size = Vector3::new(1.0, 1.0, 1.0);
            for d in 0..dim {
                n[d] = divisions(hi[d] - lo[d], h);
                size[d] = (hi[d] - lo[d]) / n[d] as f64;
            }
            grids.push(BlockGrid {
                min: *lo,
                max: *hi,
                n,
                first: elements.len(),
            });
            // node lattice of the block: order * n + 1 per direction
            let m: Vec<usize> = (0..3)
                .map(|d| if d < dim { order * n[d] + 1 } else { 1 })
                .collect();
            let mut local = vec![0u32; m[0] * m[1] * m[2]];
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let mut x = Vector3::zeros();
                        let ijk = [i, j, k];
                        for d in 0..dim {
                            x[d] = if ijk[d] == m[d] - 1 {
                                hi[d]
                            } else {
                                lo[d] + ijk[d] as f64 * size[d] / order as f64
                            };
                        }
                        let id = *index.entry(key(&x)).or_insert_with(|| {
                            nodes.push(x);
                            (nodes.len() - 1) as u32
                        });
                        local[i + m[0] * (j + m[1] * k)] = id;
                    }
                }
            }
            for ek in 0..n[2] {
                for ej in 0..n[1] {
                    for ei in 0..n[0] {
                        let e = [ei, ej, ek];
                        let conn = (0..re.nodes)
                            .map(|l| {
                                let li = re.node_index(l);
                                let g: Vec<usize> = (0..3)
                                    .map(|d| if d < dim { order * e[d] + li[d] } else { 0 })
                                    .collect();
                                local[g[0] + m[0] * (g[1] + m[1] * g[2])]
                            })
                            .collect();
                        let mut min = Vector3::zeros();
                        for d in 0..dim {
                            min[d] = lo[d] + e[d] as f64 * size[d];
                        }
                        elements.push(Element {
                            nodes: conn,
                            min,
                            size,
                            mapped: false,
                            tag: 0,
                        });
                    }
                }
            }
        }
        let tol = 1e-6 * smallest;
        let fixed = nodes
            .iter()
            .map(|x| {
                clamps
                    .iter()
                    .any(|(a, b)| (0..dim).all(|d| x[d] >= a[d] - tol && x[d] <= b[d] + tol))
            })
            .collect();
        Self {
            dim,
            re,
            nodes,
            elements,
            fixed,
            blocks: grids,
            bins: None,
        }
    }

    /// A mesh of isoparametric elements (node indices in local order, and a tag each) of order `order`,
    /// with the nodes `fixed` held; `Err(tag)` names the element whose Jacobian is not positive at a Gauss point or a
    /// node (inverted, or numbered clockwise).
    pub fn from_elements(
        dim: usize,
        order: usize,
        nodes: Vec<Vector3<f64>>,
        cells: Vec<(Vec<u32>, u64)>,
        fixed: Vec<bool>,
    ) -> Result<Self, u64> {
        let re = RefElement::new(dim, order);
        let corners: Vec<usize> = (0..1usize << dim)
            .map(|c| {
                let m = order + 1;
                let i = |d: usize| if c >> d & 1 == 1 { order } else { 0 };
                i(0) + m * (i(1) + if dim == 3 { m * i(2) } else { 0 })
            })
            .collect();
        let mut elements = Vec::with_capacity(cells.len());
        for (conn, tag) in cells {
            let mut lo = Vector3::repeat(f64::INFINITY);
            for &n in &conn {
                lo = lo.inf(&nodes[n as usize]);
            }
            // Shortest edge between corners that differ in one index.
            let mut h = f64::INFINITY;
            for (a, &ca) in corners.iter().enumerate() {
                for (b, &cb) in corners.iter().enumerate() {
                    if (a ^ b).count_ones() == 1 {
                        let e = nodes[conn[ca] as usize] - nodes[conn[cb] as usize];
                        h = h.min(e.norm());
                    }
                }
            }
            let mut size = Vector3::repeat(h);
            if dim == 2 {
                size[2] = 1.0;
                lo[2] = 0.0;
            }
            elements.push(Element {
                nodes: conn,
                min: lo,
                size,
                mapped: true,
                tag,
            });
        }
        let mut mesh = Self {
            dim,
            re,
            nodes,
            elements,
            fixed,
            blocks: Vec::new(),
            bins: None,
        };
        // Positive Jacobian at every Gauss point and node.
        let mut probe_points: Vec<[f64; 3]> = mesh.re.gauss.iter().map(|(xi, _)| *xi).collect();
        for l in 0..mesh.re.nodes {
            let idx = mesh.re.node_index(l);
            let mut xi = [0.0; 3];
            for d in 0..dim {
                xi[d] = -1.0 + 2.0 * idx[d] as f64 / order as f64;
            }
            probe_points.push(xi);
        }
        for e in 0..mesh.elements.len() {
            for xi in &probe_points {
                if mesh.gradients(e, xi).1 <= 0.0 {
                    return Err(mesh.elements[e].tag);
                }
            }
        }
        mesh.bin();
        Ok(mesh)
    }

    fn bin(&mut self) {
        let dim = self.dim;
        let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = self
            .elements
            .iter()
            .map(|e| {
                let mut lo = Vector3::repeat(f64::INFINITY);
                let mut hi = Vector3::repeat(f64::NEG_INFINITY);
                for &n in &e.nodes {
                    lo = lo.inf(&self.nodes[n as usize]);
                    hi = hi.sup(&self.nodes[n as usize]);
                }
                // Curved (second-order) edges may bulge past the nodes' box a little.
                let grow = 0.25 * (hi - lo).max() + 1e-12;
                (lo.add_scalar(-grow), hi.add_scalar(grow))
            })
            .collect();
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        let mut mean = 0.0;
        for (a, b) in &boxes {
            lo = lo.inf(a);
            hi = hi.sup(b);
            mean += (b - a).max();
        }
        mean /= boxes.len().max(1) as f64;
        let cell = mean.max(1e-12);
        let mut n = [1usize; 3];
        for d in 0..dim {
            n[d] = (((hi[d] - lo[d]) / cell).ceil() as usize).clamp(1, 4096);
        }
        let cell_of =
            |x: f64, d: usize| (((x - lo[d]) / cell).floor().max(0.0) as usize).min(n[d] - 1);
        let mut cells = vec![Vec::new(); n[0] * n[1] * n[2]];
        for (e, (a, b)) in boxes.iter().enumerate() {
            let (i0, i1) = (cell_of(a[0], 0), cell_of(b[0], 0));
            let (j0, j1) = (cell_of(a[1], 1), cell_of(b[1], 1));
            let (k0, k1) = if dim == 3 {
                (cell_of(a[2], 2), cell_of(b[2], 2))
            } else {
                (0, 0)
            };
            for k in k0..=k1 {
                for j in j0..=j1 {
                    for i in i0..=i1 {
                        cells[i + n[0] * (j + n[1] * k)].push(e as u32);
                    }
                }
            }
        }
        self.bins = Some(Bins {
            lo,
            cell,
            n,
            cells,
            boxes,
        });
    }

    /// The body's area (2D) or volume (3D), by the elements' Gauss rules.
    pub fn measure(&self) -> f64 {
        (0..self.elements.len())
            .map(|e| {
                self.re
                    .gauss
                    .iter()
                    .map(|(xi, w)| w * self.gradients(e, xi).1)
                    .sum::<f64>()
            })
            .sum()
    }

    /// Reference point `xi` mapped to space in element `e`.
    pub fn map(&self, e: usize, xi: &[f64; 3]) -> Vector3<f64> {
        let el = &self.elements[e];
        if !el.mapped {
            let mut x = Vector3::zeros();
            for d in 0..self.dim {
                x[d] = el.min[d] + 0.5 * (xi[d] + 1.0) * el.size[d];
            }
            return x;
        }
        let n = self.re.shape(xi);
        let mut x = Vector3::zeros();
        for (a, s) in n.iter().enumerate() {
            x += *s * self.nodes[el.nodes[a] as usize];
        }
        x
    }

    /// The shape functions' gradients in space at reference point `xi` of element `e`, one per local
    /// node, and the Jacobian determinant `det dx/dxi` there.
    pub fn gradients(&self, e: usize, xi: &[f64; 3]) -> (Vec<[f64; 3]>, f64) {
        let el = &self.elements[e];
        let dim = self.dim;
        let g = self.re.shape_grad(xi);
        if !el.mapped {
            let det: f64 = (0..dim).map(|d| 0.5 * el.size[d]).product();
            let grads = g
                .into_iter()
                .map(|ga| {
                    let mut p = [0.0; 3];
                    for d in 0..dim {
                        p[d] = ga[d] * 2.0 / el.size[d];
                    }
                    p
                })
                .collect();
            return (grads, det);
        }
        let j = self.jacobian(e, &g);
        let det = j.determinant();
        let Some(inv) = j.try_inverse() else {
            return (vec![[0.0; 3]; g.len()], 0.0);
        };
        // grad N_a = J^-T dN_a/dxi
        let grads = g
            .iter()
            .map(|ga| {
                let mut p = [0.0; 3];
                for r in 0..dim {
                    p[r] = (0..dim).map(|c| inv[(c, r)] * ga[c]).sum();
                }
                p
            })
            .collect();
        (grads, det)
    }

    /// `dx/dxi` of mapped element `e` from the shape functions' reference gradients `g`:
    /// `J_ij = sum_a x_a,i dN_a/dxi_j` (identity outside the first `dim` rows and columns).
    fn jacobian(&self, e: usize, g: &[[f64; 3]]) -> nalgebra::Matrix3<f64> {
        let el = &self.elements[e];
        let mut j = nalgebra::Matrix3::<f64>::identity();
        for r in 0..self.dim {
            for c in 0..self.dim {
                j[(r, c)] = 0.0;
            }
        }
        for (a, ga) in g.iter().enumerate() {
            let x = self.nodes[el.nodes[a] as usize];
            for r in 0..self.dim {
                for c in 0..self.dim {
                    j[(r, c)] += x[r] * ga[c];
                }
            }
        }
        j
    }

    /// Inverse map in element `e` by Newton's method from the centre: the reference point of `x`, if
    /// it converges inside the element (a relative tolerance of 1e-9).
    fn inverse(&self, e: usize, x: &Vector3<f64>) -> Option<[f64; 3]> {
        let dim = self.dim;
        let mut xi = [0.0; 3];
        let scale = self.elements[e].size[0].max(1e-300);
        for _ in 0..30 {
            let r = self.map(e, &xi) - x;
            if r.norm() <= 1e-12 * scale {
                break;
            }
            let j = self.jacobian(e, &self.re.shape_grad(&xi));
            let inv = j.try_inverse()?;
            let step = inv * r;
            for d in 0..dim {
                xi[d] -= step[d];
                if !xi[d].is_finite() || xi[d].abs() > 3.0 {
                    return None;
                }
            }
        }
        if (self.map(e, &xi) - x).norm() > 1e-9 * scale {
            return None;
        }
        let tol = 1e-9;
        if (0..dim).all(|d| xi[d].abs() <= 1.0 + tol) {
            for c in xi.iter_mut().take(dim) {
                *c = c.clamp(-1.0, 1.0);
            }
            Some(xi)
        } else {
            None
        }
    }

    /// The element holding reference point `x` (the first block's, on a shared face) and the point's
    /// reference coordinates in it; `None` outside the body (beyond a relative tolerance of 1e-9).
    pub fn locate(&self, x: &Vector3<f64>) -> Option<(usize, [f64; 3])> {
        if let Some(b) = &self.bins {
            let mut c = [0usize; 3];
            for d in 0..self.dim {
                let s = ((x[d] - b.lo[d]) / b.cell).floor();
                if s < 0.0 || s >= b.n[d] as f64 {
                    return None;
                }
                c[d] = s as usize;
            }
            for &e in &b.cells[c[0] + b.n[0] * (c[1] + b.n[1] * c[2])] {
                let (lo, hi) = &b.boxes[e as usize];
                if (0..self.dim).all(|d| x[d] >= lo[d] && x[d] <= hi[d]) {
                    if let Some(xi) = self.inverse(e as usize, x) {
                        return Some((e as usize, xi));
                    }
                }
            }
            return None;
        }
        for g in &self.blocks {
            let tol = 1e-9 * (g.max - g.min).norm();
            if !(0..self.dim).all(|d| x[d] >= g.min[d] - tol && x[d] <= g.max[d] + tol) {
                continue;
            }
            let mut e = [0usize; 3];
            let mut xi = [0.0; 3];
            for d in 0..self.dim {
                let h = (g.max[d] - g.min[d]) / g.n[d] as f64;
                let s = ((x[d] - g.min[d]) / h).clamp(0.0, g.n[d] as f64);
                e[d] = (s.floor() as usize).min(g.n[d] - 1);
                xi[d] = 2.0 * (s - e[d] as f64) - 1.0;
            }
            let idx = g.first + e[0] + g.n[0] * (e[1] + g.n[1] * e[2]);
            return Some((idx, xi));
        }
        None
    }

    /// The first pair of blocks `(i, j)` that touch but whose nodes do not coincide there: a node of
    /// block `i` on block `j`'s closed box that is not on `j`'s node lattice (the mesh would be cracked
    /// along their common face). `None` when every touching pair conforms.
    pub fn nonconforming(&self) -> Option<(usize, usize)> {
        let p = self.re.order as f64;
        for (i, gi) in self.blocks.iter().enumerate() {
            for (j, gj) in self.blocks.iter().enumerate() {
                if i == j {
                    continue;
                }
                let tol = 1e-9 * (gj.max - gj.min).norm();
                let inside = |x: &Vector3<f64>| {
                    (0..self.dim).all(|d| x[d] >= gj.min[d] - tol && x[d] <= gj.max[d] + tol)
                };
                let on_lattice = |x: &Vector3<f64>| {
                    (0..self.dim).all(|d| {
                        let step = (gj.max[d] - gj.min[d]) / (gj.n[d] as f64 * p);
                        let s = (x[d] - gj.min[d]) / step;
                        (s - s.round()).abs() < 1e-6
                    })
                };
                // the nodes of block i's elements
                let last = if i + 1 < self.blocks.len() {
                    self.blocks[i + 1].first
                } else {
                    self.elements.len()
                };
                for e in &self.elements[gi.first..last] {
                    for &n in &e.nodes {
                        let x = &self.nodes[n as usize];
                        if inside(x) && !on_lattice(x) {
                            return Some((i, j));
                        }
                    }
                }
            }
        }
        None
    }

    /// The smallest element side, m.
    pub fn min_size(&self) -> f64 {
        self.elements
            .iter()
            .map(|e| {
                (0..self.dim)
                    .map(|d| e.size[d])
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Linear sub-cells of the node lattice (each element split into `order^dim` quads or hexes), as
    /// VTK connectivity in VTK's corner order, with the element each came from and its centre's
    /// reference coordinates there.
    pub fn sub_cells(&self) -> Vec<([u32; 8], usize, [f64; 3])> {
        let p = self.re.order;
        let m = p + 1;
        let mut out = Vec::new();
        let corners2 = [[0, 0], [1, 0], [1, 1], [0, 1]];
        let corners3 = [
            [0, 0, 0],
            [1, 0, 0],
            [1, 1, 0],
            [0, 1, 0],
            [0, 0, 1],
            [1, 0, 1],
            [1, 1, 1],
            [0, 1, 1],
        ];
        for (ei, e) in self.elements.iter().enumerate() {
            let kz = if self.dim == 3 { p } else { 1 };
            for sk in 0..kz {
                for sj in 0..p {
                    for si in 0..p {
                        let mut c = [0u32; 8];
                        let s = [si, sj, sk];
                        let lid =
                            |o: [usize; 3]| (s[0] + o[0]) + m * ((s[1] + o[1]) + m * (s[2] + o[2]));
                        if self.dim == 2 {
                            for (q, o) in corners2.iter().enumerate() {
                                c[q] = e.nodes[lid([o[0], o[1], 0])];
                            }
                        } else {
                            for (q, o) in corners3.iter().enumerate() {
                                c[q] = e.nodes[lid(*o)];
                            }
                        }
                        let mut xi = [0.0; 3];
                        for d in 0..self.dim {
                            xi[d] = -1.0 + (2.0 * s[d] as f64 + 1.0) / p as f64;
                        }
                        out.push((c, ei, xi));
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Turek & Hron's beam written as one block from x = 0.2 with a clamp box to x = 0.249 (the SPH
    /// solid's natural way at dx = 2 mm), element size 0.01: the block is cut at 0.249, so the clamped
    /// nodes are exactly those with x <= 0.249 (before, the nearest node line, 0.245, ended the clamp).
    #[test]
    fn clamp_edges_are_mesh_lines() {
        let v = |x: f64, y: f64| Vector3::new(x, y, 0.0);
        let blocks = [(v(0.2, 0.19), v(0.6, 0.21))];
        let clamps = [(v(0.2, 0.19), v(0.249, 0.21))];
        let pieces = split_at_clamps(2, &blocks, &clamps, 1e-9);
        assert_eq!(pieces.len(), 2);
        assert!((pieces[0].1[0] - 0.249).abs() < 1e-15 && pieces[1].2 == 0);
        let cut: Vec<_> = pieces.iter().map(|(a, b, _)| (*a, *b)).collect();
        let m = Mesh::build(2, 2, 0.01, &cut, &clamps);
        assert_eq!(m.nonconforming(), None);
        for (x, f) in m.nodes.iter().zip(&m.fixed) {
            assert_eq!(*f, x[0] <= 0.249 + 1e-12, "node at {x:?}");
        }
        assert!(m.nodes.iter().any(|x| (x[0] - 0.249).abs() < 1e-12));
        // a clamp box that does not reach a block leaves it whole; faces on the block's own ends cut nothing
        let far = [(v(0.0, 0.0), v(0.1, 0.1))];
        assert_eq!(split_at_clamps(2, &blocks, &far, 1e-9).len(), 1);
        let ends = [(v(0.2, 0.19), v(0.6, 0.21))];
        assert_eq!(split_at_clamps(2, &blocks, &ends, 1e-9).len(), 1);
    }

    /// Two touching blocks share their common nodes: 2 x 1 and 1 x 1 Q9 elements side by side give
    /// (2*3 + 1) x 3 nodes, and points are found in the right element.
    #[test]
    fn touching_blocks_share_nodes() {
        let b = [
            (Vector3::new(0.0, 0.0, 0.0), Vector3::new(2.0, 1.0, 0.0)),
            (Vector3::new(2.0, 0.0, 0.0), Vector3::new(3.0, 1.0, 0.0)),
        ];
        let m = Mesh::build(
            2,
            2,
            1.0,
            &b,
            &[(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 1.0, 0.0))],
        );
        assert_eq!(m.elements.len(), 3);
        assert_eq!(m.nodes.len(), 7 * 3);
        assert_eq!(m.fixed.iter().filter(|f| **f).count(), 3);
        let (e, xi) = m.locate(&Vector3::new(2.5, 0.25, 0.0)).unwrap();
        assert_eq!(e, 2);
        assert!((xi[0] - 0.0).abs() < 1e-12 && (xi[1] + 0.5).abs() < 1e-12);
        assert!(m.locate(&Vector3::new(3.5, 0.5, 0.0)).is_none());
        assert_eq!(m.nonconforming(), None);
        // blocks 0.1 and 0.2 high side by side, element size 0.03: 3 and 7 divisions, which do not meet
        let b = [
            (Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.1, 0.1, 0.0)),
            (Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.2, 0.2, 0.0)),
        ];
        let m = Mesh::build(2, 2, 0.03, &b, &[]);
        assert!(m.nonconforming().is_some());
    }
}
