//! Shapes through the real binaries: a cylinder held under still water (2D: Archimedes' buoyancy and
//! Pascal's law), three bodies in a 3D tank (the particle count against the shapes' volumes, and no
//! fluid particle entering a body), a solid of any shape, and bad shapes refused with located errors.

use std::path::Path;
use std::process::Command;

use spillway_infra::io::vtu::read_f32_array;
use spillway_tests::*;

const RHO_G: f64 = 1000.0 * 9.81;

#[test]
fn cylinder_at_rest_carries_its_buoyancy() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("cyl");
    // The case as it is: dx = 5 mm (r = 10 dx), averaged over its last 0.5 s, after the 0.5 s gravity
    // ramp and 0.5 s of settling (the protocol of tests/hydrostatic_2d.rs).
    run_ok(
        "fluid-solver",
        &[
            "run",
            case("cylinder_at_rest_2d.toml").to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    let (header, rows) = read_probes(&dir);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let t0 = 1.0;
    // Archimedes: the water's force on a body held under it is rho g times its area (N/m), upward.
    // Within 3%, the tolerance of Pascal's law in tests/hydrostatic_2d.rs (the stair-stepped disc itself
    // holds 0.6% more area than pi r^2 at this dx).
    let buoyancy = RHO_G * std::f64::consts::PI * 0.05 * 0.05;
    let fy = mean_after(&rows, col("f_cyl_y"), t0);
    let fx = mean_after(&rows, col("f_cyl_x"), t0);
    eprintln!("buoyancy {fy:.3} N/m against {buoyancy:.3} N/m; horizontal {fx:.3} N/m");
    assert!(
        (fy - buoyancy).abs() < 0.03 * buoyancy,
        "buoyancy {fy} N/m against {buoyancy} N/m"
    );
    // Symmetry: no net horizontal force (the same 3% of the buoyancy).
    assert!(fx.abs() < 0.03 * buoyancy, "horizontal force {fx} N/m");
    // Pascal's law 2 cm out of the cylinder's surface, above, beside and under it (3%).
    for (name, depth) in [("q_top", 0.08), ("q_side", 0.15), ("q_bottom", 0.22)] {
        let p = mean_after(&rows, col(name), t0);
        let want = RHO_G * depth;
        eprintln!("{name}: {p:.1} Pa against {want:.1} Pa");
        assert!(
            (p - want).abs() < 0.03 * want,
            "{name}: {p} Pa against {want} Pa"
        );
    }
}

#[test]
fn three_bodies_in_a_3d_tank() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("s3d");
    run_ok(
        "fluid-solver",
        &[
            "run",
            case("shapes_3d.toml").to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "end_time=0.1",
        ],
    );
    let summary = read_summary(&dir);
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["particles_outside_domain"], 0);
    // The water block's count against its volume: the box less the sphere, the cylinder and the wedge,
    // within half a lattice cell across the removed bodies' surfaces that lie in the water.
    let dx: f64 = 0.01;
    let pi = std::f64::consts::PI;
    let (rs, rc, lc) = (0.04, 0.025, 0.2);
    let slope = (0.1f64 * 0.1 + 0.06 * 0.06).sqrt() * 0.2;
    let volume = 0.4 * 0.2 * 0.2
        - 4.0 / 3.0 * pi * rs * rs * rs
        - pi * rc * rc * lc
        - 0.5 * 0.1 * 0.06 * 0.2;
    let surface = 4.0 * pi * rs * rs + 2.0 * pi * rc * lc + slope;
    let n = summary["fluid_particles"].as_f64().unwrap();
    eprintln!(
        "water: {n} particles = {:.5e} m^3 against {volume:.5e} m^3",
        n * dx.powi(3)
    );
    assert!((n * dx.powi(3) - volume).abs() <= 0.5 * surface * dx);

    // Impermeability: after 0.1 s under gravity no fluid particle lies inside a body by more than dx/2
    // (the particles' own half-spacing), nor outside the tank.
    let files = pvd_files(&dir.join("fluid.pvd"));
    let pts = read_f32_array(files.last().unwrap(), "Points").unwrap();
    let nf = n as usize;
    let tol = 0.5 * dx;
    for p in pts.chunks(3).take(nf) {
        let [x, y, z] = [p[0] as f64, p[1] as f64, p[2] as f64];
        let ds = ((x - 0.22).powi(2) + (y - 0.1).powi(2) + (z - 0.1).powi(2)).sqrt();
        assert!(ds > rs - tol, "fluid inside the sphere at {p:?}");
        let dc = ((x - 0.075).powi(2) + (z - 0.125).powi(2)).sqrt();
        assert!(dc > rc - tol, "fluid inside the cylinder at {p:?}");
        // The wedge: above the slope z = 0.6 (x - 0.3) for x in [0.3, 0.4].
        if x > 0.3 + tol {
            assert!(z > 0.6 * (x - 0.3) - tol, "fluid inside the wedge at {p:?}");
        }
        assert!(
            x > -tol && x < 0.4 + tol && y > -tol && y < 0.2 + tol && z > -tol,
            "{p:?}"
        );
    }
}

/// Writes `text` as `name` in `dir`, returning the path.
fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const SOLID_HEAD: &str = "name = \"s\"\ndimension = 2\nend_time = 0.01\noutput_interval = 0.01\n\
    [solid]\ndx = 0.002\ndensity = 1000.0\nyoungs_modulus = 1e6\npoisson_ratio = 0.3\n";

#[test]
fn a_solid_of_any_shape() {
    let dir = tempfile::tempdir().unwrap();
    // A triangle of legs 0.1 m clamped along its base: the SPH solid fills it.
    let c = write(
        dir.path(),
        "tri.toml",
        &format!(
            "{SOLID_HEAD}[[solid.blocks]]\nshape = \"polygon\"\npoints = [[0, 0], [0.1, 0], [0, 0.1]]\n\
             [[solid.clamps]]\nmin = [0, 0]\nmax = [0.1, 0.004]\n"
        ),
    );
    let o = run_ok("solid-solver", &["check", c.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.contains("solid.blocks[0]: polygon of 3 vertices"))
        .unwrap_or_else(|| panic!("no shape line:\n{text}"));
    let n: f64 = line
        .split(": ")
        .nth(2)
        .and_then(|s| s.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    // Area 0.005 m^2, within half a cell across the perimeter (0.2 + 0.1 sqrt 2 m).
    let dx: f64 = 0.002;
    let perimeter = 0.2 + 0.1 * 2f64.sqrt();
    assert!(
        (n * dx * dx - 0.005).abs() <= 0.5 * perimeter * dx,
        "{line}"
    );
    let out = dir.path().join("run");
    run_ok(
        "solid-solver",
        &["run", c.to_str().unwrap(), "--out", out.to_str().unwrap()],
    );
    assert_eq!(read_summary(&out)["status"], "completed");

    // The finite-element solid meshes boxes only: the triangle is refused, naming the key and the way.
    let o = Command::new(binary("fem-solid"))
        .args(["check", c.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("solid.blocks[0]") && err.contains("solid.fem.mesh"),
        "{err}"
    );
}

/// `fluid-solver check` of `case` fails with exit code 2 and every `want` in its message, with no panic.
fn refused(case: &Path, want: &[&str]) {
    assert_refused("fluid-solver", &["check", case.to_str().unwrap()], want);
}

#[test]
fn bad_shapes_are_located_errors() {
    let dir = tempfile::tempdir().unwrap();
    let head =
        "name = \"b\"\ndimension = 3\nend_time = 0.1\noutput_interval = 0.1\n[fluid]\ndx = 0.01\n";
    // An STL with a missing facet (the wedge without its last triangle).
    let wedge = std::fs::read_to_string(case("geometry/wedge.stl")).unwrap();
    let cut = wedge.rfind("  facet").unwrap();
    write(
        dir.path(),
        "open.stl",
        &(wedge[..cut].to_string() + "endsolid wedge\n"),
    );
    let c = write(
        dir.path(),
        "open.toml",
        &format!("{head}[[fluid.blocks]]\nshape = \"mesh\"\nfile = \"open.stl\"\nscale = 0.001\n"),
    );
    refused(&c, &["fluid.blocks[0].file", "open.stl", "not closed"]);
    // A shape too small for the lattice, and one outside the domain.
    let c = write(
        dir.path(),
        "small.toml",
        &format!(
            "{head}domain = {{ min = [0, 0, 0], max = [1, 1, 1] }}\n\
             [[fluid.blocks]]\nshape = \"sphere\"\ncenter = [0.5, 0.5, 0.5]\nradius = 0.001\n\
             [[fluid.blocks]]\nshape = \"cylinder\"\nstart = [0.5, 0.5, 0.9]\nend = [0.5, 0.5, 1.2]\nradius = 0.05\n"
        ),
    );
    refused(
        &c,
        &[
            "fluid.blocks[0]",
            "holds no particle",
            "fluid.blocks[1]",
            "outside fluid.domain",
        ],
    );
    // A huge shape is sized from its volume before any particle is made: 4.2e15 sites.
    let c = write(
        dir.path(),
        "huge.toml",
        &format!(
            "{}[[fluid.blocks]]\nshape = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1.0\n",
            head.replace("dx = 0.01", "dx = 1e-5")
        ),
    );
    let o = Command::new(binary("fluid-solver"))
        .args(["check", c.to_str().unwrap()])
        .env_remove("SPILLWAY_MAX_MEMORY")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("fluid.dx") && err.contains("would need about"),
        "{err}"
    );
    // 2D: a self-intersecting polygon; a block overlapping an obstacle not subtracted from it.
    let head2 = head.replace("dimension = 3", "dimension = 2");
    let c = write(
        dir.path(),
        "bow.toml",
        &format!(
            "{head2}[[fluid.blocks]]\nshape = \"polygon\"\npoints = [[0, 0], [0.2, 0.2], [0.2, 0], [0, 0.2]]\n\
             [[fluid.blocks]]\nmin = [1, 0]\nmax = [1.2, 0.2]\n\
             [[fluid.walls]]\nkind = \"solid\"\nshape = \"circle\"\ncenter = [1.1, 0.1]\nradius = 0.03\n"
        ),
    );
    refused(
        &c,
        &[
            "fluid.blocks[0].points",
            "intersects itself",
            "fluid.blocks[1]",
            "overlaps the wall particles of fluid.walls[0]",
        ],
    );
}
