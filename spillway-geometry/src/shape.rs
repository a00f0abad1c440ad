//! Resolved shapes: signed distance, inside test, bounds and measures.
//!
//! Points are `[f64; 3]` (z ignored in 2D). The signed distance is negative inside. Boxes, discs,
//! balls and cylinders are exact closed forms; polygons and triangle meshes go through parry (winding
//! number and segment projection in 2D; BVH projection with pseudo-normals in 3D, which needs a closed,
//! consistently oriented surface, checked when the file is read). A difference `A - B - C` takes
//! `max(d_A, -d_B, -d_C)`: the exact sign, and a distance that is exact wherever one surface is nearest.

use parry2d_f64::math::Vector as V2;
use parry2d_f64::query::PointQuery as _;
use parry2d_f64::shape::Polyline;
use parry3d_f64::math::Vector as V3;
use parry3d_f64::query::PointQueryWithLocation as _;
use parry3d_f64::shape::TriMesh;

/// A point (z = 0 and ignored in 2D).
pub type P3 = [f64; 3];

/// One primitive.
#[derive(Clone)]
pub enum Primitive {
    /// `[min, max]`.
    Box {
        /// Lower corner.
        min: P3,
        /// Upper corner.
        max: P3,
    },
    /// Disc (2D) or ball (3D).
    Ball {
        /// Centre.
        center: P3,
        /// Radius.
        radius: f64,
    },
    /// Cylinder with flat ends at `start` and `end` (3D).
    Cylinder {
        /// One end's centre.
        start: P3,
        /// The other end's centre.
        end: P3,
        /// Radius.
        radius: f64,
    },
    /// Simple polygon (2D).
    Polygon {
        /// Vertices in order (not repeated at the end).
        vertices: Vec<V2>,
        /// The closed outline, for distances.
        outline: Polyline,
    },
    /// Closed, outward-oriented triangle mesh (3D).
    Mesh {
        /// The mesh with pseudo-normals (parry's `ORIENTED`).
        mesh: TriMesh,
        /// Where it came from, for messages.
        source: String,
        /// Enclosed volume, m^3.
        volume: f64,
        /// Surface area, m^2.
        area: f64,
    },
}

impl std::fmt::Debug for Primitive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe())
    }
}

fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: P3) -> f64 {
    dot(a, a).sqrt()
}

impl Primitive {
    /// Signed distance from `p` to the surface, negative inside (`dim` = 2 or 3).
    pub fn signed_distance(&self, p: P3, dim: usize) -> f64 {
        match self {
            Primitive::Box { min, max } => {
                let mut outside = 0.0f64;
                let mut inside = f64::NEG_INFINITY;
                for d in 0..dim {
                    let c = 0.5 * (min[d] + max[d]);
                    let q = (p[d] - c).abs() - 0.5 * (max[d] - min[d]);
                    outside += q.max(0.0).powi(2);
                    inside = inside.max(q);
                }
                outside.sqrt() + inside.min(0.0)
            }
            Primitive::Ball { center, radius } => {
                let mut r = sub(p, *center);
                if dim == 2 {
                    r[2] = 0.0;
                }
                norm(r) - radius
            }
            Primitive::Cylinder { start, end, radius } => {
                let axis = sub(*end, *start);
                let len = norm(axis);
                let u = [axis[0] / len, axis[1] / len, axis[2] / len];
                let r = sub(p, *start);
                let t = dot(r, u);
                let radial = norm([r[0] - t * u[0], r[1] - t * u[1], r[2] - t * u[2]]);
                let dr = radial - radius;
                let da = (t - 0.5 * len).abs() - 0.5 * len;
                (dr.max(0.0).powi(2) + da.max(0.0).powi(2)).sqrt() + dr.max(da).min(0.0)
            }
            Primitive::Polygon { vertices, outline } => {
                let q = V2::new(p[0], p[1]);
                let d = outline.distance_to_local_point(q, false);
                if parry2d_f64::utils::point_in_poly2d(q, vertices) {
                    -d
                } else {
                    d
                }
            }
            Primitive::Mesh { mesh, .. } => {
                let q = V3::new(p[0], p[1], p[2]);
                let (proj, _) = mesh.project_local_point_and_get_location(q, false);
                let d = (proj.point - q).length();
                if proj.is_inside {
                    -d
                } else {
                    d
                }
            }
        }
    }

    /// Bounding box `(min, max)` (z = 0 in 2D).
    pub fn bounds(&self, dim: usize) -> (P3, P3) {
        let (lo, hi) = match self {
            Primitive::Box { min, max } => (*min, *max),
            Primitive::Ball { center, radius } => {
                (center.map(|c| c - radius), center.map(|c| c + radius))
            }
            Primitive::Cylinder { start, end, radius } => {
                // Exact box of the two end discs: half-extent r sqrt(1 - u_d^2) about each end.
                let axis = sub(*end, *start);
                let len = norm(axis);
                let mut lo = [0.0; 3];
                let mut hi = [0.0; 3];
                for d in 0..3 {
                    let u = axis[d] / len;
                    let e = radius * (1.0 - u * u).max(0.0).sqrt();
                    lo[d] = start[d].min(end[d]) - e;
                    hi[d] = start[d].max(end[d]) + e;
                }
                (lo, hi)
            }
            Primitive::Polygon { vertices, .. } => {
                let mut lo = [f64::INFINITY, f64::INFINITY, 0.0];
                let mut hi = [f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0];
                for v in vertices {
                    lo[0] = lo[0].min(v.x);
                    lo[1] = lo[1].min(v.y);
                    hi[0] = hi[0].max(v.x);
                    hi[1] = hi[1].max(v.y);
                }
                (lo, hi)
            }
            Primitive::Mesh { mesh, .. } => {
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                for v in mesh.vertices() {
                    for d in 0..3 {
                        lo[d] = lo[d].min(v[d]);
                        hi[d] = hi[d].max(v[d]);
                    }
                }
                (lo, hi)
            }
        };
        let mut lo = lo;
        let mut hi = hi;
        if dim == 2 {
            lo[2] = 0.0;
            hi[2] = 0.0;
        }
        (lo, hi)
    }

    /// Area (2D) or volume (3D), m^2 or m^3.
    pub fn measure(&self, dim: usize) -> f64 {
        use std::f64::consts::PI;
        match self {
            Primitive::Box { min, max } => (0..dim).map(|d| max[d] - min[d]).product(),
            Primitive::Ball { radius, .. } => {
                if dim == 2 {
                    PI * radius * radius
                } else {
                    4.0 / 3.0 * PI * radius.powi(3)
                }
            }
            Primitive::Cylinder { start, end, radius } => {
                PI * radius * radius * norm(sub(*end, *start))
            }
            Primitive::Polygon { vertices, .. } => polygon_area(vertices).abs(),
            Primitive::Mesh { volume, .. } => *volume,
        }
    }

    /// Perimeter (2D) or surface area (3D), m or m^2.
    pub fn boundary_measure(&self, dim: usize) -> f64 {
        use std::f64::consts::PI;
        match self {
            Primitive::Box { min, max } => {
                let e: Vec<f64> = (0..dim).map(|d| max[d] - min[d]).collect();
                if dim == 2 {
                    2.0 * (e[0] + e[1])
                } else {
                    2.0 * (e[0] * e[1] + e[1] * e[2] + e[0] * e[2])
                }
            }
            Primitive::Ball { radius, .. } => {
                if dim == 2 {
                    2.0 * PI * radius
                } else {
                    4.0 * PI * radius * radius
                }
            }
            Primitive::Cylinder { start, end, radius } => {
                2.0 * PI * radius * (norm(sub(*end, *start)) + radius)
            }
            Primitive::Polygon { vertices, .. } => {
                let n = vertices.len();
                (0..n)
                    .map(|i| (vertices[(i + 1) % n] - vertices[i]).length())
                    .sum()
            }
            Primitive::Mesh { area, .. } => *area,
        }
    }

    /// One line for `check`: `circle r = 0.05 m at (0.5, 0.2)`.
    pub fn describe(&self) -> String {
        let pt = |p: &P3| format!("({}, {}, {})", p[0], p[1], p[2]);
        match self {
            Primitive::Box { min, max } => format!("box {} .. {}", pt(min), pt(max)),
            Primitive::Ball { center, radius } => format!("ball r = {radius} m at {}", pt(center)),
            Primitive::Cylinder { start, end, radius } => {
                format!("cylinder r = {radius} m from {} to {}", pt(start), pt(end))
            }
            Primitive::Polygon { vertices, .. } => {
                format!("polygon of {} vertices", vertices.len())
            }
            Primitive::Mesh { mesh, source, .. } => {
                format!("mesh {source} ({} triangles)", mesh.indices().len())
            }
        }
    }
}

/// Signed area of a polygon (positive counter-clockwise).
pub fn polygon_area(v: &[V2]) -> f64 {
    let n = v.len();
    0.5 * (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
}

/// A resolved shape: a primitive minus others.
#[derive(Clone, Debug)]
pub struct Shape {
    /// 2 or 3.
    pub dim: usize,
    /// The base.
    pub base: Primitive,
    /// Shapes removed from it.
    pub minus: Vec<Shape>,
    /// Lattice anchor: sites at `anchor + (i + 1/2) dx`.
    pub anchor: P3,
    /// Distance within which a point counts as on the surface (1e-9 of the base's size): far above
    /// rounding, far below any spacing.
    pub tol: f64,
}

impl Shape {
    /// Signed distance, negative inside (`max(d_base, -d_minus...)`).
    pub fn signed_distance(&self, p: P3) -> f64 {
        let mut d = self.base.signed_distance(p, self.dim);
        for m in &self.minus {
            d = d.max(-m.signed_distance(p));
        }
        d
    }

    /// Whether `p` lies inside or on the surface (within [`Shape::tol`]). A lattice site exactly on a
    /// body's surface thus belongs to the body, and to nothing it is subtracted from, however the
    /// site's coordinates were rounded.
    pub fn contains(&self, p: P3) -> bool {
        self.signed_distance(p) <= self.tol
    }

    /// Whether `p` lies inside one of the removed shapes.
    pub fn removed(&self, p: P3) -> bool {
        self.minus.iter().any(|m| m.contains(p))
    }

    /// The base's bounding box.
    pub fn bounds(&self) -> (P3, P3) {
        self.base.bounds(self.dim)
    }

    /// `(min, max)` if this is a plain box.
    pub fn as_box(&self) -> Option<(P3, P3)> {
        match (&self.base, self.minus.is_empty()) {
            (Primitive::Box { min, max }, true) => Some((*min, *max)),
            _ => None,
        }
    }

    /// The base's area or volume minus each removed shape's, where that shape lies inside the base
    /// (`None` if one does not: the difference has no closed form here).
    pub fn measure(&self) -> Option<f64> {
        let mut m = self.base.measure(self.dim);
        let (blo, bhi) = self.bounds();
        for s in &self.minus {
            let (lo, hi) = s.bounds();
            let inside = (0..self.dim).all(|d| lo[d] >= blo[d] && hi[d] <= bhi[d]);
            let corners_in = inside && s.minus.is_empty() && self.base_holds(s);
            if !corners_in {
                return None;
            }
            m -= s.measure()?;
        }
        Some(m)
    }

    fn base_holds(&self, s: &Shape) -> bool {
        // The removed shape lies inside the base when its bounding box does and the base is a box;
        // otherwise only its own primitives' boxes are known, so ask that every corner is inside.
        match self.base {
            Primitive::Box { .. } => true,
            _ => {
                let (lo, hi) = s.bounds();
                let n = 1usize << self.dim;
                (0..n).all(|c| {
                    let mut p = [0.0; 3];
                    for d in 0..self.dim {
                        p[d] = if c >> d & 1 == 1 { hi[d] } else { lo[d] };
                    }
                    self.base.signed_distance(p, self.dim) <= 0.0
                })
            }
        }
    }

    /// The base's perimeter or surface area.
    pub fn boundary_measure(&self) -> f64 {
        self.base.boundary_measure(self.dim)
            + self.minus.iter().map(|m| m.boundary_measure()).sum::<f64>()
    }

    /// One line for `check`.
    pub fn describe(&self) -> String {
        let mut s = self.base.describe();
        if self.dim == 2 {
            s = s.replace(", 0)", ")").replace("ball", "circle");
        } else {
            s = s.replace("ball", "sphere");
        }
        if !self.minus.is_empty() {
            let parts: Vec<String> = self.minus.iter().map(|m| m.describe()).collect();
            s = format!("{s} minus [{}]", parts.join("; "));
        }
        s
    }
}
