//! The finite-element solid (`fem-solid`) run as a binary on the solid cases the SPH solid runs, against
//! Euler-Bernoulli, the Turek & Hron 2006 CSM3 benchmark and its own contract (errors, outputs).

use std::path::Path;
use std::process::Command;

use spillway_tests::{binary, case, pvd_files, read_summary, run_ok};

fn fem_run(case_file: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run".to_string(),
        case_file.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    run_ok("fem-solid", &a);
    let s = read_summary(out);
    assert_eq!(s["status"], "completed", "{s}");
    s
}

/// Source: Euler-Bernoulli first mode of the plane-strain cantilever (Gray, Monaghan & Swift 2001's
/// plate; `E' H^2 k^4 / (12 rho)`), the issue's bound: period and first amplitude within 1% with the
/// default mesh (two Q9 elements through the thickness, 52 in all; the SPH solid needs H/20 for 2.3%).
#[test]
fn oscillating_plate_matches_euler_bernoulli_within_one_percent() {
    let dir = tempfile::tempdir().unwrap();
    let s = fem_run(&case("oscillating_plate_2d.toml"), dir.path(), &[]);
    let a = &s["analytic"]["tip_dy"];
    let period = a["period_rel_error"].as_f64().unwrap();
    let amp = a["amplitude_rel_error"].as_f64().unwrap();
    eprintln!(
        "oscillating plate, {} elements: period {period:+.4}, amplitude {amp:+.4}",
        s["elements"]
    );
    assert!(period.abs() < 0.01, "period error {period}");
    assert!(amp.abs() < 0.01, "amplitude error {amp}");
    assert!(s["elements"].as_u64().unwrap() <= 60, "{}", s["elements"]);
}

/// Source: Euler-Bernoulli static deflection of a cantilever under its own weight,
/// `q L^4 / (8 E' I)`, in plane strain (`E' = E / (1 - nu^2)`) and plane stress (`E' = E`,
/// `solid.plane = "stress"`); bound 1% (shear deformation, which the beam theory leaves out, adds
/// about 0.4% at L/H = 10).
#[test]
fn gravity_cantilever_matches_euler_bernoulli_within_one_percent() {
    let dir = tempfile::tempdir().unwrap();
    let mut analytic = Vec::new();
    for plane in ["strain", "stress"] {
        let out = dir.path().join(plane);
        let s = fem_run(
            &case("cantilever_gravity_2d.toml"),
            &out,
            &["--set", &format!("solid.plane=\"{plane}\"")],
        );
        let a = &s["analytic"]["tip_dy"];
        let e = a["rel_error"].as_f64().unwrap();
        eprintln!(
            "gravity cantilever, plane {plane}: tip deflection {e:+.4} against Euler-Bernoulli"
        );
        assert!(e.abs() < 0.01, "plane {plane}: tip deflection error {e}");
        // at rest by the end (critically damped): the residual motion is far below the deflection
        let res = a["residual_motion"].as_f64().unwrap();
        assert!(res < 1e-3 * a["analytic"].as_f64().unwrap().abs(), "{a}");
        analytic.push(a["analytic"].as_f64().unwrap());
    }
    // plane stress bends with E, plane strain with E / (1 - nu^2): the references differ by 1 - nu^2
    let nu: f64 = 0.3;
    let ratio = analytic[1] / analytic[0];
    assert!(
        (ratio - 1.0 / (1.0 - nu * nu)).abs() < 1e-9,
        "reference ratio {ratio}"
    );
}

/// Source: Turek & Hron 2006, CSM3 (large deflection, Saint Venant-Kirchhoff, dynamic): point A
/// `u_y = -63.607 +- 65.160 mm` at 1.0995 Hz, `u_x = -14.305 +- 14.305 mm`. At the CI's coarse mesh (two
/// Q9 elements through the thickness, 35 along; the converged mesh is within 0.8% of every value,
/// docs/validation/fem_solid.md) over the two periods from t = 1 s (the case's `[solid.probes.periodic]`,
/// compared in `summary.json`): means and amplitudes within 2%, frequency within 1%.
#[test]
fn turek_hron_csm3_large_deflection() {
    let dir = tempfile::tempdir().unwrap();
    let s = fem_run(
        &case("turek_hron_csm3.toml"),
        dir.path(),
        &["--end-time", "3.0", "--set", "solid.fem.element_size=0.01"],
    );
    // the summary's comparison with the case's [solid.probes.periodic] (measured from t = 1 s)
    let a = &s["analytic"];
    let m = |p: &str, k: &str| a[p]["measured"][k].as_f64().unwrap();
    let (mx, ax) = (m("a_dx", "mean"), m("a_dx", "amplitude"));
    let (my, ay, fy) = (
        m("a_dy", "mean"),
        m("a_dy", "amplitude"),
        m("a_dy", "frequency"),
    );
    eprintln!(
        "CSM3, {} elements: u_x {:.3} +- {:.3} mm, u_y {:.3} +- {:.3} mm at {fy:.4} Hz",
        s["elements"],
        mx * 1e3,
        ax * 1e3,
        my * 1e3,
        ay * 1e3
    );
    let err = a["a_dy"]["frequency_rel_error"].as_f64().unwrap();
    assert!((err - (fy / 1.0995 - 1.0)).abs() < 1e-12, "{a}");
    let rel = |a: f64, b: f64| a / b - 1.0;
    assert!(rel(my, -63.607e-3).abs() < 0.02, "u_y mean {my}");
    assert!(rel(ay, 65.160e-3).abs() < 0.02, "u_y amplitude {ay}");
    assert!(rel(mx, -14.305e-3).abs() < 0.02, "u_x mean {mx}");
    assert!(rel(ax, 14.305e-3).abs() < 0.02, "u_x amplitude {ax}");
    assert!(rel(fy, 1.0995).abs() < 0.01, "frequency {fy}");
}

/// The 3D cantilever under its own weight (L = 0.2 m, H = 0.02 m along y, 0.02 m wide, nu = 0, critically
/// damped), with `clamp` appended (its clamp box, or a Gmsh mesh's section), written into `dir`.
fn cantilever_3d(dir: &Path, clamp: &str) -> std::path::PathBuf {
    let file = dir.join("cantilever_3d.toml");
    let text = r#"name = "cantilever_3d"
dimension = 3
end_time = 0.1
output_interval = 0.05
probe_interval = 0.0005
gravity = [0.0, -9.81, 0.0]

[solid]
dx = 0.0025
density = 1000.0
youngs_modulus = 5.0e7
poisson_ratio = 0.0

[solid.numerics]
damping = 240.0

[[solid.blocks]]
min = [-0.02, -0.01, 0.0]
max = [0.2, 0.01, 0.02]

[[solid.probes]]
name = "tip_dy"
kind = "displacement"
point = [0.2, 0.0, 0.01]
component = "y"

[solid.probes.analytic]
kind = "cantilever-gravity"
length = 0.2
thickness = 0.02

"#;
    std::fs::write(&file, format!("{text}{clamp}")).unwrap();
    file
}

/// A 3D cantilever of hex27 elements under its own weight: with `nu = 0` the beam's modulus is `E`
/// exactly (no plane-strain or anticlastic factor), so the plane-strain Euler-Bernoulli reference
/// (`E' = E` at `nu = 0`) applies; bound 1.5% (shear adds about 0.6% at L/H = 10, nu = 0).
#[test]
fn cantilever_3d_hex27_matches_euler_bernoulli() {
    let dir = tempfile::tempdir().unwrap();
    let file = cantilever_3d(
        dir.path(),
        "[[solid.clamps]]\nmin = [-0.02, -0.01, 0.0]\nmax = [0.0, 0.01, 0.02]\n",
    );
    let out = dir.path().join("out");
    let s = fem_run(&file, &out, &[]);
    let e = s["analytic"]["tip_dy"]["rel_error"].as_f64().unwrap();
    eprintln!("3D cantilever, {} hex27: tip {e:+.4}", s["elements"]);
    assert!(e.abs() < 0.015, "tip deflection error {e}");
    assert_eq!(s["dimension"], 3);
}

/// The output contract: a PVD of the mesh whose VTUs hold cells (quads, four per Q9 element) with
/// stress, and points with displacement.
#[test]
fn outputs_are_meshes_with_cells() {
    let dir = tempfile::tempdir().unwrap();
    let s = fem_run(
        &case("cantilever_gravity_2d.toml"),
        dir.path(),
        &["--end-time", "0.01"],
    );
    let files = pvd_files(&dir.path().join("solid.pvd"));
    assert!(files.len() >= 2);
    let text = String::from_utf8_lossy(&std::fs::read(&files[1]).unwrap()).into_owned();
    let cells = 4 * s["elements"].as_u64().unwrap();
    assert!(
        text.contains(&format!("NumberOfCells=\"{cells}\"")),
        "{}",
        &text[..400]
    );
    for name in ["displacement", "von_mises", "stress_xy"] {
        assert!(text.contains(&format!("Name=\"{name}\"")), "{name}");
    }
    // the displacement field is the deformed points minus the reference ones: nonzero after a step
    let d = spillway_infra::io::vtu::read_f32_array(&files[1], "displacement").unwrap();
    assert!(d.iter().any(|x| x.abs() > 0.0));
    assert!(dir.path().join("tip_dy.png").exists());
}

fn refused(args: &[&str]) -> String {
    let o = Command::new(binary("fem-solid"))
        .args(args)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Bad `[solid.fem]` keys are errors located at their key, all at once, before anything runs.
#[test]
fn bad_fem_keys_are_located_errors() {
    let c = case("cantilever_gravity_2d.toml");
    let c = c.to_str().unwrap();
    let err = refused(&[
        "check",
        c,
        "--set",
        "solid.fem.order=3",
        "--set",
        "solid.fem.newmark_gamma=0.2",
        "--set",
        "solid.fem.element_size=-1",
    ]);
    for key in [
        "solid.fem.order",
        "solid.fem.newmark_gamma",
        "solid.fem.element_size",
    ] {
        assert!(err.contains(key), "{key} missing in:\n{err}");
    }
    assert!(err.contains("3 errors"), "{err}");
    // a standalone run takes whole steps: an interval that is not a multiple of the step is refused
    let err = refused(&["check", c, "--set", "solid.fem.time_step=0.0003"]);
    assert!(
        err.contains("solid.fem.time_step") && err.contains("probe_interval = 0.0005"),
        "{err}"
    );
    // a mesh beyond the machine's memory is refused before it is built, at the key that sizes it
    let err = refused(&["check", c, "--set", "solid.fem.element_size=1e-6"]);
    assert!(
        err.contains("solid.fem.element_size") && err.contains("finite-element nodes"),
        "{err}"
    );
    let err = refused(&["check", c, "--set", "solid.fem.lawn=\"x\""]);
    assert!(
        err.contains("solid.fem.lawn") && err.contains("law"),
        "{err}"
    );
}

/// One case file serves both solvers: the SPH solid accepts a case with `[solid.fem]`, and fem-solid
/// accepts one with the SPH solid's numerics, listing them as not applying.
#[test]
fn one_case_file_serves_both_solid_solvers() {
    let c = case("turek_hron_csm3.toml");
    run_ok("solid-solver", &["check", c.to_str().unwrap()]);
    let o = run_ok(
        "fem-solid",
        &[
            "check",
            case("oscillating_plate_2d.toml").to_str().unwrap(),
            "--set",
            "solid.numerics.artificial_viscosity=0.2",
        ],
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("not applying       solid.numerics.artificial_viscosity"),
        "{text}"
    );
}

/// A run stopped at a checkpoint and continued with `--restart latest` writes the same probes and mesh
/// files, bit for bit, as the run that was not stopped (the conservation of the state across a restart).
#[test]
fn restart_is_bit_identical() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let c = case("turek_hron_csm3.toml");
    let set = ["--set", "solid.fem.element_size=0.01"];
    let mut full = vec!["--end-time", "1.0"];
    full.extend(set);
    fem_run(&c, &a, &full);
    let mut first = vec!["--end-time", "0.6", "--checkpoint-every", "0.25"];
    first.extend(set);
    fem_run(&c, &b, &first);
    let mut second = vec!["--end-time", "1.0", "--restart", "latest"];
    second.extend(set);
    fem_run(&c, &b, &second);
    let read = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(read(&a.join("probes.csv")), read(&b.join("probes.csv")));
    let (fa, fb) = (
        pvd_files(&a.join("solid.pvd")),
        pvd_files(&b.join("solid.pvd")),
    );
    assert_eq!(fa.len(), fb.len());
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(read(x), read(y), "{} differs", x.display());
    }
}

/// The cantilevers again, on meshes Gmsh made (`cases/geometry/make_meshes.py`): unstructured Q9
/// quadrangles in 2D, transfinite hex27 in 3D, clamped by a physical group. The same Euler-Bernoulli
/// bounds as the structured meshes (1% in 2D, 1.5% in 3D), and within 0.5% of the structured 2D mesh
/// (two discretisations of one body).
#[test]
fn gmsh_meshes_match_euler_bernoulli() {
    let dir = tempfile::tempdir().unwrap();
    let c = case("cantilever_gravity_2d.toml");
    let mesh = [
        "--set",
        "solid.fem.mesh=\"geometry/cantilever_q9.msh\"",
        "--set",
        "solid.fem.clamp_groups=[\"clamp\"]",
    ];
    let s = fem_run(&c, &dir.path().join("q9"), &mesh);
    let e = s["analytic"]["tip_dy"]["rel_error"].as_f64().unwrap();
    eprintln!(
        "Gmsh Q9 cantilever ({} elements): tip {e:+.4}",
        s["elements"]
    );
    assert!(e.abs() < 0.01, "tip deflection error {e}");
    let st = fem_run(&c, &dir.path().join("structured"), &[]);
    let (a, b) = (
        s["analytic"]["tip_dy"]["measured"].as_f64().unwrap(),
        st["analytic"]["tip_dy"]["measured"].as_f64().unwrap(),
    );
    assert!(
        (a - b).abs() < 0.005 * b.abs(),
        "Gmsh {a} against structured {b}"
    );

    let msh = case("geometry/cantilever_hex27.msh");
    let file = cantilever_3d(
        dir.path(),
        &format!(
            "[solid.fem]\nmesh = \"{}\"\nclamp_groups = [\"clamp\"]\n",
            msh.display()
        ),
    );
    let s = fem_run(&file, &dir.path().join("hex27"), &[]);
    let e = s["analytic"]["tip_dy"]["rel_error"].as_f64().unwrap();
    eprintln!(
        "Gmsh hex27 cantilever ({} elements): tip {e:+.4}",
        s["elements"]
    );
    assert!(e.abs() < 0.015, "tip deflection error {e}");
}

/// A curved body: the quarter-ring cantilever of `curved_cantilever_2d.toml` on its Gmsh mesh, at rest
/// under its own weight, against Castigliano's theorem on the thin curved beam (the case's header):
/// dy = -0.3669 q R^4/(E'I), |dx| = 0.2511 q R^4/(E'I). Bound 3%: the terms the thin-beam energy leaves
/// out (axial, shear, the Winkler curvature correction) are of order (t/R)^2 = 3.3%.
#[test]
fn curved_cantilever_matches_castigliano() {
    let dir = tempfile::tempdir().unwrap();
    fem_run(&case("curved_cantilever_2d.toml"), dir.path(), &[]);
    let (header, rows) = spillway_tests::read_probes(dir.path());
    assert_eq!(header, ["t", "tip_dy", "tip_dx"]);
    let last = rows.last().unwrap();
    let (q, r, t) = (1000.0 * 9.81 * 0.02, 0.11f64, 0.02f64);
    let scale = q * r.powi(4) / (5.0e7 / (1.0 - 0.09) * t.powi(3) / 12.0);
    let (dy, dx) = (-0.366_850_3 * scale, 0.251_106_4 * scale);
    eprintln!(
        "curved cantilever: dy {:.4e} against {dy:.4e}, dx {:.4e} against {dx:.4e}",
        last[1], last[2]
    );
    assert!(
        (last[1] - dy).abs() < 0.03 * dy.abs(),
        "dy {} against {dy}",
        last[1]
    );
    assert!(
        (last[2].abs() - dx).abs() < 0.03 * dx,
        "dx {} against {dx}",
        last[2]
    );
}

/// A Gmsh mesh's problems are located errors at `solid.fem.*`, naming the file.
#[test]
fn bad_meshes_are_located_errors() {
    let c = case("cantilever_gravity_2d.toml");
    let c = c.to_str().unwrap();
    let err = refused(&[
        "check",
        c,
        "--set",
        "solid.fem.mesh=\"geometry/cantilever_q9.msh\"",
        "--set",
        "solid.fem.clamp_groups=[\"wall\"]",
        "--set",
        "solid.fem.order=1",
    ]);
    assert!(
        err.contains("solid.fem.clamp_groups[0]")
            && err.contains("`wall`")
            && err.contains("`clamp`"),
        "{err}"
    );
    assert!(
        err.contains("solid.fem.order") && err.contains("comes from the mesh"),
        "{err}"
    );
    let err = refused(&["check", c, "--set", "solid.fem.mesh=\"nowhere.msh\""]);
    assert!(
        err.contains("solid.fem.mesh") && err.contains("nowhere.msh"),
        "{err}"
    );
    // A 2D mesh for a 3D case.
    let err = refused(&[
        "check",
        c,
        "--set",
        "solid.fem.mesh=\"geometry/cantilever_hex27.msh\"",
    ]);
    assert!(err.contains("3D cells") && err.contains("2D"), "{err}");
}
