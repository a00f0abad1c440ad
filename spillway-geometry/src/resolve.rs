//! From a case's shape keys to a [`Shape`], every problem recorded against its key: a key that does
//! not belong to the shape, a wrong dimension, a self-intersecting polygon, an STL that is not closed.

use std::path::Path;

use parry2d_f64::math::Vector as V2;
use parry3d_f64::math::Vector as V3;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};
use spillway_infra::case::Checker;

use crate::shape::{polygon_area, Primitive, Shape, P3};
use crate::spec::{ShapeKind, ShapeSpec};

/// Resolves `spec` (at `key`) for a `dim`-dimensional case whose file lies in `dir`; `None` (with
/// every error recorded) if it is bad.
pub fn resolve(
    ck: &mut Checker,
    key: &str,
    spec: &ShapeSpec,
    dim: usize,
    dir: &Path,
) -> Option<Shape> {
    let kind = spec.shape.unwrap_or(ShapeKind::Box);
    let k = |name: &str| format!("{key}.{name}");

    // Keys given that this shape does not take.
    let given: [(&str, bool); 11] = [
        ("min", spec.min.is_some()),
        ("max", spec.max.is_some()),
        ("center", spec.center.is_some()),
        ("radius", spec.radius.is_some()),
        ("start", spec.start.is_some()),
        ("end", spec.end.is_some()),
        ("points", spec.points.is_some()),
        ("file", spec.file.is_some()),
        ("scale", spec.scale.is_some()),
        ("translate", spec.translate.is_some()),
        ("anchor", spec.anchor.is_some()),
    ];
    let takes: &[&str] = match kind {
        ShapeKind::Box => &["min", "max"],
        ShapeKind::Circle | ShapeKind::Sphere => &["center", "radius"],
        ShapeKind::Cylinder => &["start", "end", "radius"],
        ShapeKind::Polygon => &["points", "file", "scale", "translate"],
        ShapeKind::Mesh => &["file", "scale", "translate"],
    };
    let mut ok = true;
    for (name, is) in given {
        if is && name != "anchor" && !takes.contains(&name) {
            ck.error(
                &k(name),
                format!(
                    "does not apply to shape = \"{}\" (its keys: {})",
                    kind.name(),
                    takes.join(", ")
                ),
            );
            ok = false;
        }
    }

    // Dimension.
    let wrong_dim = match (kind, dim) {
        (ShapeKind::Circle, 3) => {
            Some("a circle is 2D; in 3D use shape = \"sphere\" (or \"cylinder\")")
        }
        (ShapeKind::Sphere, 2) => Some("a sphere is 3D; in 2D use shape = \"circle\""),
        (ShapeKind::Cylinder, 2) => {
            Some("a cylinder is 3D; in 2D its section is shape = \"circle\"")
        }
        (ShapeKind::Polygon, 3) => {
            Some("a polygon is 2D; in 3D give a closed surface with shape = \"mesh\"")
        }
        (ShapeKind::Mesh, 2) => Some("a mesh (STL) is 3D; in 2D use shape = \"polygon\""),
        _ => None,
    };
    if let Some(m) = wrong_dim {
        ck.error(&k("shape"), m);
        return None;
    }

    let need = |ck: &mut Checker, name: &str, v: &Option<Vec<f64>>| -> Option<P3> {
        match v {
            None => {
                ck.error(
                    &k(name),
                    format!("missing key (shape = \"{}\" needs `{name}`)", kind.name()),
                );
                None
            }
            Some(v) => ck.vector(&k(name), v, dim).then(|| to_p3(v)),
        }
    };
    let radius = |ck: &mut Checker| -> Option<f64> {
        match spec.radius {
            None => {
                ck.error(
                    &k("radius"),
                    format!("missing key (shape = \"{}\" needs `radius`)", kind.name()),
                );
                None
            }
            Some(r) => ck.positive(&k("radius"), r, "m").then_some(r),
        }
    };

    let base = match kind {
        ShapeKind::Box => {
            let (a, b) = (need(ck, "min", &spec.min), need(ck, "max", &spec.max));
            let (a, b) = (a?, b?);
            if let Some(d) = (0..dim).find(|&d| a[d] >= b[d]) {
                ck.error(
                    &k("max"),
                    format!(
                        "must exceed `min` in every component; component {d}: min {} >= max {}",
                        a[d], b[d]
                    ),
                );
                return None;
            }
            Primitive::Box { min: a, max: b }
        }
        ShapeKind::Circle | ShapeKind::Sphere => {
            let c = need(ck, "center", &spec.center);
            let r = radius(ck);
            Primitive::Ball {
                center: c?,
                radius: r?,
            }
        }
        ShapeKind::Cylinder => {
            let (a, b) = (need(ck, "start", &spec.start), need(ck, "end", &spec.end));
            let r = radius(ck);
            let (a, b, r) = (a?, b?, r?);
            let len = (0..3).map(|d| (b[d] - a[d]).powi(2)).sum::<f64>().sqrt();
            if len <= 1e-12 * r.max(1.0) {
                ck.error(
                    &k("end"),
                    "must differ from `start` (they are the axis' two ends)",
                );
                return None;
            }
            Primitive::Cylinder {
                start: a,
                end: b,
                radius: r,
            }
        }
        ShapeKind::Polygon => polygon(ck, key, spec, dir)?,
        ShapeKind::Mesh => mesh(ck, key, spec, dir)?,
    };
    if !ok {
        return None;
    }

    let anchor = match &spec.anchor {
        Some(a) => ck.vector(&k("anchor"), a, dim).then(|| to_p3(a))?,
        None => match base {
            Primitive::Box { min, .. } => min,
            _ => [0.0; 3],
        },
    };

    let mut minus = Vec::new();
    for (i, s) in spec
        .subtract
        .as_deref()
        .unwrap_or_default()
        .iter()
        .enumerate()
    {
        let sk = format!("{key}.subtract[{i}]");
        if s.anchor.is_some() {
            ck.error(
                &format!("{sk}.anchor"),
                "a removed shape has no lattice of its own (give `anchor` on the shape it is removed from)",
            );
        }
        if let Some(m) = resolve(ck, &sk, s, dim, dir) {
            minus.push(m);
        }
    }
    if minus.len() != spec.subtract.as_ref().map_or(0, |s| s.len()) {
        return None;
    }
    let (lo, hi) = base.bounds(dim);
    let size = (0..dim)
        .map(|d| (hi[d] - lo[d]).powi(2))
        .sum::<f64>()
        .sqrt();
    Some(Shape {
        dim,
        base,
        minus,
        anchor,
        tol: 1e-9 * size,
    })
}

fn to_p3(v: &[f64]) -> P3 {
    let mut p = [0.0; 3];
    for (d, x) in v.iter().take(3).enumerate() {
        p[d] = *x;
    }
    p
}

/// `scale` (positive, default 1) and `translate` (`dim` components, default 0).
fn transform(ck: &mut Checker, key: &str, spec: &ShapeSpec, dim: usize) -> Option<(f64, P3)> {
    let scale = spec.scale.unwrap_or(1.0);
    let mut ok = ck.positive(&format!("{key}.scale"), scale, "1");
    let mut shift = [0.0; 3];
    if let Some(t) = &spec.translate {
        ok &= ck.vector(&format!("{key}.translate"), t, dim);
        shift = to_p3(t);
    }
    ok.then_some((scale, shift))
}

fn polygon(ck: &mut Checker, key: &str, spec: &ShapeSpec, dir: &Path) -> Option<Primitive> {
    let (vk, mut pts) = match (&spec.points, &spec.file) {
        (Some(_), Some(_)) => {
            ck.error(&format!("{key}.file"), "give `points` or `file`, not both");
            return None;
        }
        (None, None) => {
            ck.error(
                &format!("{key}.points"),
                "missing key (shape = \"polygon\" needs `points`, or a `file` of vertices)",
            );
            return None;
        }
        (Some(p), None) => {
            let vk = format!("{key}.points");
            if spec.scale.is_some() || spec.translate.is_some() {
                ck.error(
                    &format!("{key}.points"),
                    "`scale` and `translate` apply to a polygon `file` (give `points` in metres)",
                );
                return None;
            }
            let mut pts = Vec::new();
            for (i, v) in p.iter().enumerate() {
                if !ck.vector(&format!("{vk}[{i}]"), v, 2) {
                    return None;
                }
                pts.push(V2::new(v[0], v[1]));
            }
            (vk, pts)
        }
        (None, Some(f)) => {
            let vk = format!("{key}.file");
            let (scale, shift) = transform(ck, key, spec, 2)?;
            let path = dir.join(f);
            match read_polygon(&path) {
                Ok(p) => (
                    vk,
                    p.into_iter()
                        .map(|[x, y]| V2::new(x * scale + shift[0], y * scale + shift[1]))
                        .collect(),
                ),
                Err(e) => {
                    ck.error(&vk, e);
                    return None;
                }
            }
        }
    };
    // The closing vertex may be written out; drop it.
    if pts.len() > 1 && pts.first() == pts.last() {
        pts.pop();
    }
    if pts.len() < 3 {
        ck.error(
            &vk,
            format!("a polygon needs at least 3 vertices, got {}", pts.len()),
        );
        return None;
    }
    if let Some((i, j)) = self_intersection(&pts) {
        let n = pts.len();
        ck.error(
            &vk,
            format!(
                "the polygon intersects itself: edge {i} ({:?} to {:?}) meets edge {j} ({:?} to {:?}); \
                 give the vertices in order around the outline",
                [pts[i].x, pts[i].y],
                [pts[(i + 1) % n].x, pts[(i + 1) % n].y],
                [pts[j].x, pts[j].y],
                [pts[(j + 1) % n].x, pts[(j + 1) % n].y],
            ),
        );
        return None;
    }
    let scale = pts
        .iter()
        .map(|p| p.length())
        .fold(0.0f64, f64::max)
        .max(1e-300);
    if polygon_area(&pts).abs() <= 1e-12 * scale * scale {
        ck.error(
            &vk,
            "the polygon encloses no area (its vertices are collinear)",
        );
        return None;
    }
    let mut closed = pts.clone();
    closed.push(pts[0]);
    let outline = parry2d_f64::shape::Polyline::new(closed, None);
    Some(Primitive::Polygon {
        vertices: pts,
        outline,
    })
}

/// The first pair of edges `(i, j)` that meet other than at a shared vertex.
fn self_intersection(p: &[V2]) -> Option<(usize, usize)> {
    use parry2d_f64::utils::{segments_intersection2d, SegmentsIntersection};
    let n = p.len();
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (p[i], p[(i + 1) % n]);
            let (c, d) = (p[j], p[(j + 1) % n]);
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            match segments_intersection2d(a, b, c, d, 0.0) {
                None => {}
                // Neighbouring edges share a vertex; folding back along each other is an overlap.
                Some(SegmentsIntersection::Point { .. }) if adjacent => {}
                Some(_) => return Some((i, j)),
            }
        }
    }
    None
}

/// Vertices from a text file: `x y` per line, `#` comments, spaces, tabs, commas or semicolons
/// between the numbers.
pub fn read_polygon(path: &Path) -> Result<Vec<[f64; 2]>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read the polygon file {}: {e}", path.display()))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let nums: Result<Vec<f64>, _> = line
            .split(|c: char| c.is_whitespace() || c == ',' || c == ';')
            .filter(|s| !s.is_empty())
            .map(str::parse::<f64>)
            .collect();
        match nums {
            Ok(v) if v.len() == 2 && v.iter().all(|x| x.is_finite()) => out.push([v[0], v[1]]),
            _ => {
                return Err(format!(
                    "{}:{}: expected two numbers (x y), got `{line}`",
                    path.display(),
                    n + 1
                ))
            }
        }
    }
    Ok(out)
}

fn mesh(ck: &mut Checker, key: &str, spec: &ShapeSpec, dir: &Path) -> Option<Primitive> {
    let fk = format!("{key}.file");
    let Some(f) = &spec.file else {
        ck.error(&fk, "missing key (shape = \"mesh\" needs an STL `file`)");
        return None;
    };
    let (scale, shift) = transform(ck, key, spec, 3)?;
    let path = dir.join(f);
    match read_mesh(&path, scale, shift) {
        Ok(m) => Some(m),
        Err(e) => {
            ck.error(&fk, e);
            None
        }
    }
}

/// Reads a closed surface from an STL file (ASCII or binary), scaled then translated, oriented
/// outward.
pub fn read_mesh(path: &Path, scale: f64, shift: P3) -> Result<Primitive, String> {
    let shown = path.display();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext != "stl" {
        return Err(format!(
            "{shown}: only STL surfaces are read (a `.stl` file, ASCII or binary); export the part as STL"
        ));
    }
    let mut file = std::fs::File::open(path).map_err(|e| format!("cannot read {shown}: {e}"))?;
    let stl =
        stl_io::read_stl(&mut file).map_err(|e| format!("{shown} is not a readable STL: {e}"))?;
    if stl.faces.is_empty() {
        return Err(format!("{shown} holds no triangle"));
    }
    let vertices: Vec<V3> = stl
        .vertices
        .iter()
        .map(|v| {
            V3::new(
                v[0] as f64 * scale + shift[0],
                v[1] as f64 * scale + shift[1],
                v[2] as f64 * scale + shift[2],
            )
        })
        .collect();
    let mut indices: Vec<[u32; 3]> = stl
        .faces
        .iter()
        .map(|f| f.vertices.map(|i| i as u32))
        .collect();
    closed_surface(&vertices, &indices).map_err(|e| format!("{shown}: {e}"))?;
    // Volume by the divergence theorem; a negative one means the triangles face inward.
    let (mut volume, mut area) = (0.0, 0.0);
    for t in &indices {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        volume += a.dot(b.cross(c)) / 6.0;
        area += 0.5 * (b - a).cross(c - a).length();
    }
    if volume < 0.0 {
        for t in &mut indices {
            t.swap(1, 2);
        }
        volume = -volume;
    }
    if volume <= 0.0 {
        return Err(format!("{shown}: the surface encloses no volume"));
    }
    let mesh = TriMesh::with_flags(vertices, indices, TriMeshFlags::ORIENTED)
        .map_err(|e| format!("{shown}: {e}"))?;
    Ok(Primitive::Mesh {
        mesh,
        source: path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        volume,
        area,
    })
}

/// A closed, consistently oriented, manifold surface: each directed edge appears once and its reverse
/// once. STL vertices are merged by exact bits when read, so a gap of any width is a hole here.
fn closed_surface(v: &[V3], tris: &[[u32; 3]]) -> Result<(), String> {
    use std::collections::HashMap;
    let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
    for (t, tri) in tris.iter().enumerate() {
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
            return Err(format!(
                "triangle {t} repeats a vertex (a degenerate triangle)"
            ));
        }
        for e in 0..3 {
            let (a, b) = (tri[e], tri[(e + 1) % 3]);
            if edges.insert((a, b), t).is_some() {
                let p = |i: u32| [v[i as usize].x, v[i as usize].y, v[i as usize].z];
                return Err(format!(
                    "the edge {:?} to {:?} is used twice in the same direction (triangles facing \
                     opposite ways, or more than two triangles on one edge)",
                    p(a),
                    p(b)
                ));
            }
        }
    }
    let p = |i: u32| [v[i as usize].x, v[i as usize].y, v[i as usize].z];
    let mut open: Vec<(u32, u32)> = edges
        .keys()
        .filter(|(a, b)| !edges.contains_key(&(*b, *a)))
        .copied()
        .collect();
    if !open.is_empty() {
        open.sort_unstable();
        let (a, b) = open[0];
        return Err(format!(
            "the surface is not closed: {} edges border only one triangle (the first from {:?} to {:?}); \
             a filled body needs a watertight STL",
            open.len(),
            p(a),
            p(b)
        ));
    }
    Ok(())
}
