//! The 2D dam break against Koshizuka & Oka 1996: the surge front within 25% at every experimental
//! point with T in [0.38, 2.72] and within 15% RMS (the tolerance; SPH runs ahead of this
//! experiment, whose column was released by lifting a gate), at dx = 4 mm so the test runs in seconds.
//! Also checks the output contract: case.toml, PVD + VTU, probes.csv, summary.json, the plot.

use spillway_tests::*;

#[test]
fn surge_front_matches_koshizuka_oka() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("db");
    run_ok(
        "fluid-solver",
        &[
            "run",
            case("dam_break_2d.toml").to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "fluid.dx=0.004",
        ],
    );
    let s = read_summary(&dir);
    let e = &s["probe_errors"]["front_x"][0];
    assert_eq!(e["reference"], "Koshizuka & Oka 1996 (experiment)");
    let (max, rms) = (
        e["max_rel_error"].as_f64().unwrap(),
        e["rms_rel_error"].as_f64().unwrap(),
    );
    eprintln!(
        "dam break dx = 4 mm: front error max {:.1}%, RMS {:.1}%",
        100.0 * max,
        100.0 * rms
    );
    assert_eq!(e["points"], 7, "the seven points with T in [0.38, 2.72]");
    assert!(max < 0.25, "max error {max}");
    assert!(rms < 0.15, "rms error {rms}");

    // Output contract.
    assert!(std::fs::read_to_string(dir.join("case.toml"))
        .unwrap()
        .contains("sound_speed"));
    let files = pvd_files(&dir.join("fluid.pvd"));
    assert_eq!(files.len(), 31, "outputs at t = 0, 0.01, ..., 0.3");
    let (header, rows) = read_probes(&dir);
    assert_eq!(header, ["t", "front_x", "p_right_wall", "f_right_wall_x"]);
    assert_eq!(rows.len(), 151);
    assert!(dir.join("front_x.png").exists());
    // The surge reaches the right wall (x = 0.584 m) and loads it before 0.3 s.
    let p_max = rows.iter().map(|r| r[2]).fold(0.0, f64::max);
    assert!(p_max > 500.0, "right-wall pressure peak {p_max} Pa");
    // and pushes it outwards (+x), never pulls: no tension at the wall with the corrected summation
    let f_max = rows.iter().map(|r| r[3]).fold(0.0, f64::max);
    assert!(
        f_max > 0.0 && rows.iter().all(|r| r[3] >= 0.0),
        "right-wall force {f_max} N/m"
    );
    assert_eq!(s["mass_error"], 0.0);
}
