//! The thin plate clamped at both ends (span 20 H) under its own weight, damped to rest, at 8 particles
//! through the thickness, against Euler-Bernoulli's mid-span deflection `q L^4 / (384 E' I)`
//! (`cases/clamped_plate_2d.toml`; the convergence table is `docs/validation/bending_convergence.md`).
//!
//! * The SPH solid as it is converges in bending from the soft side at first order: +20.9% at 8
//!   particles (measured 2026-12-15), so the bound here is 25% and the sign is checked.
//! * With the hourglass control of Ganzenmueller 2015 (`solid.numerics.hourglass = 10`) the same plate
//!   is +8.7%: bounded at 10%, and still from the soft side.

use crate::common;

use common::run_case;

fn mid_span_error(hourglass: f64) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plate");
    let hg = format!("solid.numerics.hourglass={hourglass}");
    let s = run_case(
        "clamped_plate_2d.toml",
        &out,
        &["--set", "solid.dx=0.00125", "--set", &hg],
    );
    assert_eq!(s["status"], "completed");
    let a = &s["analytic"]["mid_dy"];
    let (m, r) = (
        a["measured"].as_f64().unwrap(),
        a["analytic"].as_f64().unwrap(),
    );
    // q L^4 / (384 E' I) with q = 1000 * 9.81 * 0.01, L = 0.2, E' = 5e7 / 0.91, I = 1e-6 / 12, at the
    // probe particle's x (dx/2 off mid-span): 8.93e-5 m, downwards.
    assert!(
        r < 0.0 && (r.abs() - 8.93e-5).abs() < 0.01e-5,
        "analytic {r}"
    );
    let residual = a["residual_motion"].as_f64().unwrap();
    assert!(residual < 1e-3 * r.abs(), "not at rest: {residual}");
    let e = m / r - 1.0;
    eprintln!(
        "hourglass {hourglass}: mid-span {m:.4e} m vs {r:.4e} m ({:+.2}%)",
        100.0 * e
    );
    e
}

#[test]
fn sph_plate_converges_from_the_soft_side() {
    let e = mid_span_error(0.0);
    assert!(e > 0.0 && e < 0.25, "{:+.2}%", 100.0 * e);
}

#[test]
fn hourglass_control_stiffens_it_toward_euler_bernoulli() {
    let e = mid_span_error(10.0);
    assert!(e > 0.0 && e < 0.10, "{:+.2}%", 100.0 * e);
}
