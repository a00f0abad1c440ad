//! Shape tests: lattice counts against each shape's area or volume (within half a lattice cell across
//! its boundary: `|N dx^d - V| <= B dx / 2`, `B` the perimeter or surface area), the mesh queries
//! against the closed form of the same body, and the located errors of bad shapes.

use std::path::Path;

use serde::Deserialize;
use spillway_infra::case::{from_str, Checker};

use super::*;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Shapes {
    s: Vec<ShapeSpec>,
}

/// Resolves every `[[s]]` of `toml` (files relative to `dir`), returning the shapes and the checker.
fn load(toml: &str, dim: usize, dir: &Path) -> (Vec<Option<Shape>>, Checker) {
    let l = from_str::<Shapes>(toml, &dir.join("case.toml"), &[]).expect("toml");
    let mut ck = l.checker;
    let shapes = l
        .case
        .s
        .iter()
        .enumerate()
        .map(|(i, s)| resolve(&mut ck, &format!("s[{i}]"), s, dim, dir))
        .collect();
    (shapes, ck)
}

fn one(toml: &str, dim: usize, dir: &Path) -> Shape {
    let (mut s, ck) = load(toml, dim, dir);
    if let Err(e) = ck.finish() {
        panic!("{e}");
    }
    s.remove(0).expect("shape")
}

fn errors(toml: &str, dim: usize, dir: &Path) -> String {
    let (_, ck) = load(toml, dim, dir);
    match ck.finish() {
        Ok(()) => panic!("expected an error for {toml}"),
        Err(e) => e.to_string(),
    }
}

/// The count of a fill of `shape` against `measure`, within half a cell across the boundary.
fn assert_count(shape: &Shape, dx: f64, measure: f64) -> usize {
    let n = fill(shape, dx).len();
    let cell = dx.powi(shape.dim as i32);
    let tol = 0.5 * shape.boundary_measure() * dx;
    let err = (n as f64 * cell - measure).abs();
    assert!(
        err <= tol,
        "{}: {n} sites = {:.6e} against {measure:.6e} (error {err:.3e} > {tol:.3e})",
        shape.describe(),
        n as f64 * cell
    );
    n
}

#[test]
fn box_keeps_the_cells_that_fit() {
    let dir = tempfile::tempdir().unwrap();
    let s = one(
        "[[s]]\nmin = [0.0, 0.0]\nmax = [0.146, 0.292]\n",
        2,
        dir.path(),
    );
    // Today's rule (sph-core's fill_box): 73 x 146 cells of 2 mm.
    assert_eq!(fill(&s, 0.002).len(), 73 * 146);
    assert_eq!(estimate_fill(&s, 0.002), (73 * 146) as f64);
}

#[test]
fn circle_and_sphere_counts_match_their_measure() {
    let dir = tempfile::tempdir().unwrap();
    let c = one(
        "[[s]]\nshape = \"circle\"\ncenter = [0.3, 0.2]\nradius = 0.1\n",
        2,
        dir.path(),
    );
    let pi = std::f64::consts::PI;
    assert!((c.measure().unwrap() - pi * 0.01).abs() < 1e-12);
    for dx in [0.02, 0.01, 0.004] {
        assert_count(&c, dx, pi * 0.01);
    }
    let s = one(
        "[[s]]\nshape = \"sphere\"\ncenter = [0.0, 0.1, -0.2]\nradius = 0.1\n",
        3,
        dir.path(),
    );
    for dx in [0.02, 0.01] {
        assert_count(&s, dx, 4.0 / 3.0 * pi * 1e-3);
    }
}

#[test]
fn oblique_cylinder_count_matches_its_volume() {
    let dir = tempfile::tempdir().unwrap();
    let c = one(
        "[[s]]\nshape = \"cylinder\"\nstart = [0.0, 0.0, 0.0]\nend = [0.3, 0.2, 0.1]\nradius = 0.05\n",
        3,
        dir.path(),
    );
    let len = (0.09f64 + 0.04 + 0.01).sqrt();
    let v = std::f64::consts::PI * 0.0025 * len;
    assert_count(&c, 0.01, v);
    assert_count(&c, 0.005, v);
    // Every site inside is within the radius of the axis and between the ends.
    for p in fill(&c, 0.01) {
        let t = (p[0] * 0.3 + p[1] * 0.2 + p[2] * 0.1) / len;
        let r2 = p.iter().map(|x| x * x).sum::<f64>() - t * t;
        assert!(
            t > -1e-12 && t < len + 1e-12 && r2 < 0.0025 + 1e-12,
            "{p:?}: t {t}, r2 {r2}"
        );
    }
}

#[test]
fn polygon_counts_match_the_shoelace_area() {
    let dir = tempfile::tempdir().unwrap();
    // An L of area 0.3*0.1 + 0.1*0.2 = 0.05, given clockwise (orientation is free).
    let l = one(
        "[[s]]\nshape = \"polygon\"\npoints = [[0,0],[0,0.3],[0.1,0.3],[0.1,0.1],[0.3,0.1],[0.3,0]]\n",
        2,
        dir.path(),
    );
    assert!((l.measure().unwrap() - 0.05).abs() < 1e-12);
    assert_count(&l, 0.01, 0.05);
    assert_count(&l, 0.003, 0.05);
    // A sloped beach from a file, in millimetres, with comments and commas.
    std::fs::write(
        dir.path().join("beach.txt"),
        "# x, y in mm\n0, 0\n1000, 0\n1000, 250 # top of the slope\n0,0\n",
    )
    .unwrap();
    let b = one(
        "[[s]]\nshape = \"polygon\"\nfile = \"beach.txt\"\nscale = 0.001\ntranslate = [1.0, 0.0]\n",
        2,
        dir.path(),
    );
    assert!((b.measure().unwrap() - 0.125).abs() < 1e-12);
    assert_count(&b, 0.01, 0.125);
    assert!(fill(&b, 0.01)
        .iter()
        .all(|p| p[0] > 1.0 && p[1] < 0.25 * (p[0] - 1.0)));
}

#[test]
fn water_around_a_cylinder_complements_the_obstacle() {
    let dir = tempfile::tempdir().unwrap();
    let (s, ck) = load(
        "[[s]]\nmin = [0.0, 0.0]\nmax = [0.4, 0.3]\nsubtract = [{ shape = \"circle\", center = [0.2, 0.1], radius = 0.05 }]\n\
         [[s]]\nshape = \"circle\"\ncenter = [0.2, 0.1]\nradius = 0.05\n",
        2,
        dir.path(),
    );
    ck.finish().unwrap();
    let (water, obstacle) = (s[0].as_ref().unwrap(), s[1].as_ref().unwrap());
    let dx = 0.005;
    let a = 0.12 - std::f64::consts::PI * 0.0025;
    assert!((water.measure().unwrap() - a).abs() < 1e-12);
    let nw = assert_count(water, dx, a);
    let no = fill(obstacle, dx).len();
    // One lattice (the box's, anchored at the origin like the circle's): the two fill the box exactly.
    assert_eq!(nw + no, 80 * 60);
}

/// A cube `[lo, hi]^3` as 12 outward triangles.
fn cube(lo: f32, hi: f32) -> Vec<stl_io::Triangle> {
    let v = |i: usize| {
        stl_io::Vector::new([
            if i & 1 == 1 { hi } else { lo },
            if i & 2 == 2 { hi } else { lo },
            if i & 4 == 4 { hi } else { lo },
        ])
    };
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut t = Vec::new();
    for q in quads {
        for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            t.push(stl_io::Triangle {
                normal: stl_io::Vector::new([0.0, 0.0, 0.0]),
                vertices: tri.map(v),
            });
        }
    }
    t
}

/// An icosphere-like ball: an octahedron subdivided `levels` times, projected on the sphere.
fn ball(r: f64, levels: usize) -> Vec<stl_io::Triangle> {
    let mut tris: Vec<[[f64; 3]; 3]> = Vec::new();
    let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                let a = axes[0].map(|c| c * sx);
                let b = axes[1].map(|c| c * sy);
                let c = axes[2].map(|c| c * sz);
                // Outward: counter-clockwise seen from outside.
                if sx * sy * sz > 0.0 {
                    tris.push([a, b, c]);
                } else {
                    tris.push([a, c, b]);
                }
            }
        }
    }
    let unit = |p: [f64; 3]| {
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        p.map(|c| c / n)
    };
    let mid = |a: [f64; 3], b: [f64; 3]| unit([0, 1, 2].map(|d| 0.5 * (a[d] + b[d])));
    for _ in 0..levels {
        let mut next = Vec::new();
        for [a, b, c] in tris {
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        tris = next;
    }
    tris.into_iter()
        .map(|t| stl_io::Triangle {
            normal: stl_io::Vector::new([0.0, 0.0, 0.0]),
            vertices: t.map(|p| stl_io::Vector::new(p.map(|c| (c * r) as f32))),
        })
        .collect()
}

fn write_stl(path: &Path, tris: &[stl_io::Triangle]) {
    let mut f = std::fs::File::create(path).unwrap();
    stl_io::write_stl(&mut f, tris.iter()).unwrap();
}

#[test]
fn stl_cube_answers_as_the_box() {
    let dir = tempfile::tempdir().unwrap();
    write_stl(&dir.path().join("cube.stl"), &cube(0.0, 100.0));
    // In millimetres, moved by (0.5, 0, 0) m.
    let m = one(
        "[[s]]\nshape = \"mesh\"\nfile = \"cube.stl\"\nscale = 0.001\ntranslate = [0.5, 0.0, 0.0]\n",
        3,
        dir.path(),
    );
    let b = one(
        "[[s]]\nmin = [0.5, 0.0, 0.0]\nmax = [0.6, 0.1, 0.1]\n",
        3,
        dir.path(),
    );
    assert!((m.measure().unwrap() - 1e-3).abs() < 1e-12);
    // Signed distance (inside and out) equal to the box's closed form.
    let mut worst: f64 = 0.0;
    for i in 0..1000 {
        let f = |k: u32| ((i as f64 * 0.618_033_988 * k as f64).fract() - 0.5) * 0.3;
        let p = [0.55 + f(1), 0.05 + f(2), 0.05 + f(3)];
        worst = worst.max((m.signed_distance(p) - b.signed_distance(p)).abs());
    }
    assert!(worst < 1e-9, "mesh and box distances differ by {worst}");
    // Its lattice (anchored at the origin) holds 10^3 cells of 1 cm.
    assert_eq!(fill(&m, 0.01).len(), 1000);
}

#[test]
fn stl_ball_count_matches_its_volume_ascii_and_binary() {
    let dir = tempfile::tempdir().unwrap();
    let tris = ball(0.1, 4);
    write_stl(&dir.path().join("ball.stl"), &tris);
    // The same surface as ASCII STL, inward-facing (the reader turns it outward).
    let mut ascii = String::from("solid ball\n");
    for t in &tris {
        ascii.push_str("facet normal 0 0 0\nouter loop\n");
        for v in [t.vertices[0], t.vertices[2], t.vertices[1]] {
            ascii.push_str(&format!("vertex {:e} {:e} {:e}\n", v[0], v[1], v[2]));
        }
        ascii.push_str("endloop\nendfacet\n");
    }
    ascii.push_str("endsolid ball\n");
    std::fs::write(dir.path().join("ball_ascii.stl"), ascii).unwrap();
    for file in ["ball.stl", "ball_ascii.stl"] {
        let m = one(
            &format!("[[s]]\nshape = \"mesh\"\nfile = \"{file}\"\ntranslate = [0.2, 0.2, 0.2]\n"),
            3,
            dir.path(),
        );
        let v = m.measure().unwrap();
        // The polyhedron is inside the sphere and close to it.
        let sphere = 4.0 / 3.0 * std::f64::consts::PI * 1e-3;
        assert!(v < sphere && v > 0.99 * sphere, "{file}: volume {v}");
        assert_count(&m, 0.01, v);
        assert_count(&m, 0.005, v);
    }
}

#[test]
fn container_layers_lie_outside_the_surface() {
    let dir = tempfile::tempdir().unwrap();
    let c = one(
        "[[s]]\nshape = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.2\n",
        2,
        dir.path(),
    );
    let (dx, t) = (0.005, 0.015);
    let w = shell(&c, dx, t);
    for p in &w {
        let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
        assert!((0.2..0.2 + t).contains(&r), "site at r = {r}");
    }
    let ring = std::f64::consts::PI * ((0.2 + t).powi(2) - 0.04);
    let tol = 0.5 * 2.0 * std::f64::consts::PI * (0.4 + t) * dx;
    assert!((w.len() as f64 * dx * dx - ring).abs() <= tol);
    assert!(estimate_shell(&c, dx, t) >= w.len() as f64);
    // An open top: a box removed above y = 0.
    let open = one(
        "[[s]]\nshape = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.2\nsubtract = [{ min = [-1.0, 0.0], max = [1.0, 1.0] }]\n",
        2,
        dir.path(),
    );
    let w2 = shell(&open, dx, t);
    assert!(w2.iter().all(|p| p[1] < 0.0));
    let lower = w.iter().filter(|p| p[1] < 0.0).count();
    assert_eq!(w2.len(), lower);
}

#[test]
fn bad_shapes_are_located_errors() {
    let dir = tempfile::tempdir().unwrap();
    let e = errors(
        "[[s]]\nshape = \"polygon\"\npoints = [[0,0],[1,1],[1,0],[0,1]]\n",
        2,
        dir.path(),
    );
    assert!(
        e.contains("s[0].points") && e.contains("intersects itself"),
        "{e}"
    );
    let e = errors(
        "[[s]]\nshape = \"circle\"\ncenter = [0,0,0]\nradius = 1\n",
        3,
        dir.path(),
    );
    assert!(e.contains("s[0].shape") && e.contains("sphere"), "{e}");
    let e = errors(
        "[[s]]\nshape = \"circle\"\ncenter = [0,0]\nmax = [1, 1]\n",
        2,
        dir.path(),
    );
    assert!(
        e.contains("s[0].max") && e.contains("does not apply"),
        "{e}"
    );
    assert!(e.contains("s[0].radius") && e.contains("missing"), "{e}");
    let e = errors(
        "[[s]]\nshape = \"cylinder\"\nstart = [0,0,0]\nend = [0,0,0]\nradius = 1\n",
        3,
        dir.path(),
    );
    assert!(e.contains("s[0].end") && e.contains("differ"), "{e}");
    // An STL with one face missing: not closed.
    let mut open = cube(0.0, 1.0);
    open.truncate(10);
    write_stl(&dir.path().join("open.stl"), &open);
    let e = errors(
        "[[s]]\nshape = \"mesh\"\nfile = \"open.stl\"\n",
        3,
        dir.path(),
    );
    assert!(
        e.contains("s[0].file") && e.contains("open.stl") && e.contains("not closed"),
        "{e}"
    );
    // One face turned inward: inconsistent orientation.
    let mut flipped = cube(0.0, 1.0);
    flipped[0].vertices.swap(1, 2);
    flipped[1].vertices.swap(1, 2);
    write_stl(&dir.path().join("flipped.stl"), &flipped);
    let e = errors(
        "[[s]]\nshape = \"mesh\"\nfile = \"flipped.stl\"\n",
        3,
        dir.path(),
    );
    assert!(
        e.contains("flipped.stl") && e.contains("twice in the same direction"),
        "{e}"
    );
    let e = errors(
        "[[s]]\nshape = \"mesh\"\nfile = \"missing.stl\"\n",
        3,
        dir.path(),
    );
    assert!(e.contains("s[0].file") && e.contains("cannot read"), "{e}");
    std::fs::write(dir.path().join("bad.txt"), "0 0\n1 x\n").unwrap();
    let e = errors(
        "[[s]]\nshape = \"polygon\"\nfile = \"bad.txt\"\n",
        2,
        dir.path(),
    );
    assert!(e.contains("bad.txt:2") && e.contains("two numbers"), "{e}");
    let e = errors(
        "[[s]]\nmin = [0,0]\nmax = [1,1]\nsubtract = [{ shape = \"circle\", center = [0.5, 0.5] }]\n",
        2,
        dir.path(),
    );
    assert!(e.contains("s[0].subtract[0].radius"), "{e}");
}
