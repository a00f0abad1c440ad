//! Load transfer at unequal spacings: water at rest in a tank whose floor and sides are the fake solid
//! (held still), with the solid's particles at the fluid's spacing and at half of it (each sending its
//! own volume). At rest the tank must carry the water's whole weight (momentum conservation across the
//! interface: the force the fluid returns is the opposite of what the structure does to it) to 0.5%,
//! the pressure under the column is that of the same tank as fixed walls in a fluid-only run (the
//! other solver) within 2%, and no particle leaks. Against `rho g depth` both read about 3% high
//! (+2.5% in the fluid-only tank), at any resolution: on the initial lattice at h = 1.3 dx the SPH
//! pressure gradient of the symmetric momentum form is `sum_j V_j x_ij (x) grad W_ij` = 0.964 of the
//! exact one (with the lattice-sum mass that makes the density exactly rho0), so equilibrium needs a
//! 3.7% steeper pressure field; the weight it carries is exact (momentum conservation). That is the
//! fluid's discretisation, not the interface's; the figures are printed.

use std::path::Path;

use sph_core::kernel::{lattice_sum, Kernel, KernelKind};
use spillway_infra::io::vtu::read_f32_array;
use spillway_tests::{binary, pvd_files, read_probes, read_summary, run_ok};

fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temporary path")
}

const DX_F: f64 = 0.005;
/// Water column, m.
const W: f64 = 0.1;
const H: f64 = 0.1;
/// Tank wall thickness, m (at least the fluid's kernel support 2.6 dx).
const T: f64 = 0.015;
const END: f64 = 1.0;
/// Pressure probe height above the floor, m.
const Y_P: f64 = 0.01;

/// The case with `numerics` (extra `[fluid.numerics]` lines) for a solid at spacing `dx_s`.
fn case(dx_s: f64, numerics: &str) -> String {
    format!(
        r#"name = "resting_plate"
dimension = 2
end_time = {END}
output_interval = 0.25
probe_interval = 0.005

[coupling]
solid_executable = "{fake}"

[fluid]
dx = {DX_F}
[fluid.numerics]
gravity_ramp = 0.4
{numerics}
[fluid.domain]
min = [-0.03, -0.03]
max = [0.13, 0.2]
[[fluid.blocks]]
min = [0.0, 0.0]
max = [{W}, {H}]
[[fluid.probes]]
name = "p_bottom"
kind = "pressure"
point = [{xm}, {Y_P}]

[solid]
dx = {dx_s}
[[solid.blocks]]
min = [{xl}, {yl}]
max = [{xr}, 0.0]
[[solid.blocks]]
min = [{xl}, 0.0]
max = [0.0, {top}]
[[solid.blocks]]
min = [{W}, 0.0]
max = [{xr}, {top}]

[fake_solid]
motion = "fixed"
"#,
        fake = binary("fake-solid").display(),
        xm = W / 2.0,
        xl = -T,
        yl = -T,
        xr = W + T,
        top = 1.5 * H,
    )
}

/// The same tank as fixed walls (Adami pressure, as the structure's), fluid alone: its mean
/// `p_bottom` after 0.7 s.
fn fluid_only_pressure(numerics: &str) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let text = case(DX_F, numerics)
        .split("\n[solid]")
        .next()
        .unwrap()
        .replace("[coupling]\nsolid_executable", "# solid_executable")
        .replace(
            "gravity_ramp = 0.4",
            "gravity_ramp = 0.4\nwall_pressure = \"adami\"",
        );
    let walls = format!(
        "[[fluid.walls]]\nkind = \"solid\"\nmin = [{xl}, {xl}]\nmax = [{xr}, 0.0]\n\
         [[fluid.walls]]\nkind = \"solid\"\nmin = [{xl}, 0.0]\nmax = [0.0, {top}]\n\
         [[fluid.walls]]\nkind = \"solid\"\nmin = [{W}, 0.0]\nmax = [{xr}, {top}]\n",
        xl = -T,
        xr = W + T,
        top = 1.5 * H,
    );
    let file = dir.path().join("alone.toml");
    std::fs::write(&file, text + &walls).unwrap();
    let out = dir.path().join("out");
    run_ok("fluid-solver", &["run", path(&file), "--out", path(&out)]);
    let (header, rows) = read_probes(&out);
    let c = header.iter().position(|h| h == "p_bottom").unwrap();
    let tail: Vec<f64> = rows.iter().filter(|r| r[0] >= 0.7).map(|r| r[c]).collect();
    tail.iter().sum::<f64>() / tail.len() as f64
}

/// Runs the tank with the solid `ratio` times finer than the fluid and `numerics`; returns the
/// pressure under the column relative to `rho g depth`.
fn run(ratio: u32, numerics: &str) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("case.toml");
    std::fs::write(&file, case(DX_F / ratio as f64, numerics)).unwrap();
    let out = dir.path().join("out");
    run_ok("coupler", &["run", path(&file), "--out", path(&out)]);
    // The water's weight per metre of depth: N particles of the fluid's lattice-sum mass.
    let fs = read_summary(&out.join("fluid"));
    let n = fs["fluid_particles"].as_u64().expect("fluid_particles") as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, (1.3 * DX_F) as f32, 2);
    let mass = 1000.0 / lattice_sum(&kernel, DX_F as f32, 2);
    let weight = n * mass * 9.81;
    let (header, rows) = read_probes(&out);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (fy, pb) = (col("force_y"), col("p_bottom"));
    let tail: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] >= 0.7).collect();
    assert!(tail.len() > 50, "{} rows after 0.7 s", tail.len());
    let mean = |c: usize| tail.iter().map(|r| r[c]).sum::<f64>() / tail.len() as f64;
    // The fluid pushes the tank down: force_y = -weight at rest.
    let carried = -mean(fy);
    let p = mean(pb);
    let p_ref = 1000.0 * 9.81 * (H - Y_P);
    let p_alone = fluid_only_pressure(numerics);
    let e_w = (carried - weight) / weight;
    let e_p = (p - p_alone) / p_alone;
    eprintln!(
        "ratio {ratio}: carried {carried:.3} N/m of {weight:.3} ({:+.3}%); p_bottom {p:.1} Pa, \
         fixed-wall tank {p_alone:.1} ({:+.2}%), rho g depth {p_ref:.1} ({:+.2}%; fixed walls {:+.2}%)",
        100.0 * e_w,
        100.0 * e_p,
        100.0 * (p - p_ref) / p_ref,
        100.0 * (p_alone - p_ref) / p_ref,
    );
    assert!(
        e_w.abs() < 0.005,
        "ratio {ratio}: weight {:+.3}%",
        100.0 * e_w
    );
    assert!(
        e_p.abs() < 0.02,
        "ratio {ratio}: pressure {:+.2}% off the fixed-wall tank",
        100.0 * e_p
    );
    // No leak: every fluid particle is still inside the tank at the end.
    assert_eq!(fs["particles_outside_domain"], 0, "{fs}");
    let last = pvd_files(&out.join("fluid").join("fluid.pvd"))
        .pop()
        .unwrap();
    let pts = read_f32_array(&last, "Points").unwrap();
    let kinds = read_f32_array(&last, "kind").unwrap();
    let mut inside = 0;
    for (k, kind) in kinds.iter().enumerate() {
        if kind.to_bits() == 0 {
            let (x, y) = (pts[3 * k] as f64, pts[3 * k + 1] as f64);
            assert!(
                (0.0..=W).contains(&x) && y >= 0.0,
                "ratio {ratio}: a fluid particle at ({x}, {y}) left the tank"
            );
            inside += 1;
        }
    }
    assert_eq!(inside as f64, n);
    (p - p_ref) / p_ref
}

#[test]
fn resting_water_at_the_fluids_spacing() {
    run(1, "");
}

#[test]
fn resting_water_on_a_solid_twice_as_fine() {
    run(2, "");
}

/// The kernel-gradient corrected pressure gradient across the interface (the structure's terms
/// along the fluid particle's `B_i` both ways, `docs/physics.md`): the tank still carries the whole
/// weight to 0.5% and reads the fixed-wall tank's pressure within 2% (both asserted by `run`), and
/// the pressure under the column against `rho g depth`: at the fluid's spacing within 0.5% (issue
/// 23's aim for the tank at rest; measured +0.38%), with the solid twice as fine within 1.5%
/// (measured +0.99%: the finer interface adds +0.95% over the fixed-wall tank, as it adds +0.61%
/// with the standard gradient).
#[test]
fn resting_water_with_the_corrected_gradient() {
    let e1 = run(1, "pressure_gradient = \"corrected\"");
    let e2 = run(2, "pressure_gradient = \"corrected\"");
    eprintln!(
        "corrected: p_bottom {:+.2}% (ratio 1), {:+.2}% (ratio 2) off rho g depth",
        100.0 * e1,
        100.0 * e2
    );
    assert!(
        e1.abs() < 0.005,
        "ratio 1: p_bottom {:+.2}% off rho g depth",
        100.0 * e1
    );
    assert!(
        e2.abs() < 0.015,
        "ratio 2: p_bottom {:+.2}% off rho g depth",
        100.0 * e2
    );
}
