//! A slender cantilever (L/H = 10) sagging under its own weight, damped to rest, run by the real binary:
//! the tip deflection within 5% of Euler-Bernoulli (`q L^4 / (8 E' I)`, taken at the probe particle's
//! reference x).

use crate::common;

use common::run_case;

/// Resolution of this test, `dx = H / N_THICK` (the case file runs at H/20 too; at H/6 the deflection is 30%
/// too large: SPH bending converges from the soft side).
const N_THICK: f64 = 20.0;

#[test]
fn tip_deflection_matches_euler_bernoulli() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cantilever");
    let dx = format!("solid.dx={:e}", 0.02 / N_THICK);
    let s = run_case(
        "cantilever_gravity_2d.toml",
        &out,
        &["--set", &dx, "--set", "output_interval=0.05"],
    );
    assert_eq!(s["status"], "completed");
    let a = &s["analytic"]["tip_dy"];
    let (m, r) = (
        a["measured"].as_f64().unwrap(),
        a["analytic"].as_f64().unwrap(),
    );
    let residual = a["residual_motion"].as_f64().unwrap();
    eprintln!(
        "H/{N_THICK}: tip {:.4} mm vs {:.4} mm ({:+.2}%), residual motion {:.2e} mm, {} particles",
        1e3 * m,
        1e3 * r,
        100.0 * (m / r - 1.0),
        1e3 * residual,
        s["particles"]
    );
    assert!(
        r < 0.0 && (r.abs() - 1.07e-3).abs() < 0.02e-3,
        "analytic {r}"
    );
    assert!(residual < 0.01 * r.abs(), "not at rest: {residual}");
    assert!((m / r - 1.0).abs() < 0.05, "tip {m} vs {r}");
}
