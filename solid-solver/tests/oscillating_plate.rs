//! The oscillating cantilever plate of Gray, Monaghan & Swift 2001 (cases/reference/README.md section
//! 2), run by the real binary: the first-mode period within 5% of Euler-Bernoulli's 0.254 s and the first
//! amplitude within 10% of `v0/omega` (`v0` the probe particle's initial speed), and the output contract.

use crate::common;

use common::{read_probes, run_case};

/// Resolution of this test: the case's geometry at `dx = H / N_THICK`. The case itself runs at H/20 (the
/// validation resolution); at H/6 the period is 14% long and at H/10 6% long (SPH bending converges
/// from the soft side), so the test runs at H/14, the coarsest that meets the tolerance honestly.
const N_THICK: f64 = 14.0;

#[test]
fn period_and_amplitude_match_euler_bernoulli() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plate");
    let dx = format!("solid.dx={:e}", 0.02 / N_THICK);
    // One period and a bit: the same-phase zero crossing after ~0.26 s.
    let s = run_case(
        "oscillating_plate_2d.toml",
        &out,
        &[
            "--end-time",
            "0.3",
            "--set",
            &dx,
            "--set",
            "output_interval=0.1",
        ],
    );
    assert_eq!(s["status"], "completed");
    let a = &s["analytic"]["tip_dy"];
    let period = a["measured"]["period"].as_f64().unwrap();
    let amp = a["measured"]["first_amplitude"].as_f64().unwrap();
    let (t_ref, a_ref) = (
        a["analytic_period"].as_f64().unwrap(),
        a["analytic_amplitude"].as_f64().unwrap(),
    );
    eprintln!(
        "H/{N_THICK}: period {period:.4} s vs {t_ref:.4} s ({:+.2}%), amplitude {:.3} mm vs {:.3} mm ({:+.2}%), {} particles",
        100.0 * (period / t_ref - 1.0),
        1e3 * amp,
        1e3 * a_ref,
        100.0 * (amp / a_ref - 1.0),
        s["particles"]
    );
    assert!((t_ref - 0.254).abs() < 0.001, "analytic period {t_ref}");
    assert!(
        (period / t_ref - 1.0).abs() < 0.05,
        "period {period} vs {t_ref}"
    );
    assert!(
        (amp / a_ref - 1.0).abs() < 0.10,
        "amplitude {amp} vs {a_ref}"
    );

    // Output contract.
    let (header, rows) = read_probes(&out);
    assert_eq!(header, ["t", "tip_dy"]);
    assert!(rows.len() > 500 && rows[0][0] == 0.0 && rows[0][1] == 0.0);
    for f in ["case.toml", "solid.pvd", "summary.json", "tip_dy.png"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let pvd = std::fs::read_to_string(out.join("solid.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 4);
    let vtu = std::fs::read(out.join("solid/solid_00003.vtu")).unwrap();
    let head = String::from_utf8_lossy(&vtu[..vtu.len().min(4000)]);
    for field in [
        "displacement",
        "velocity",
        "von_mises",
        "stress_xy",
        "rotation_angle",
    ] {
        assert!(head.contains(field), "{field}");
    }
    assert!(s["particle_steps_per_second"].as_f64().unwrap() > 0.0);
}
