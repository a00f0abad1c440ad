//! `coupler compare` on real run folders: two coupled runs of the fakes (serial and parallel
//! explicit, the same case) and a standalone solid run (another case). The report names every run and
//! its scheme, gives a pairwise difference for each probe the coupled runs share (zero for a run
//! against itself, which fixes the interpolation's reference), notes the mismatched case, and writes
//! its files.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

const COUPLER: &str = env!("CARGO_BIN_EXE_coupler");
const FAKE_FLUID: &str = env!("CARGO_BIN_EXE_fake-fluid");
const FAKE_SOLID: &str = env!("CARGO_BIN_EXE_fake-solid");

fn coupled(out: &Path, scheme: &str) {
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cases/fake_plate_2d.toml");
    let o = Command::new(COUPLER)
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(out)
        .args(["--fluid-exe", FAKE_FLUID, "--solid-exe", FAKE_SOLID])
        .args(["--set", &format!("coupling.scheme=\"{scheme}\"")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn compare_reports_runs_differences_and_mismatches() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("serial"),
        dir.path().join("parallel"),
        dir.path().join("serial_again"),
    );
    coupled(&a, "serial-explicit");
    coupled(&b, "parallel-explicit");
    // The same run folder copied: its difference to the original must be exactly zero.
    std::fs::create_dir_all(&c).unwrap();
    for f in ["summary.json", "probes.csv"] {
        std::fs::copy(a.join(f), c.join(f)).unwrap();
    }
    // A standalone run of another case: reported, not refused.
    let plate = dir.path().join("plate");
    let case = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .join("cases/cantilever_gravity_2d.toml");
    let solid = Path::new(COUPLER).with_file_name("solid-solver");
    let o = Command::new(&solid)
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&plate)
        .args(["--set", "solid.dx=0.005", "--set", "end_time=0.01"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let report = dir.path().join("report");
    let o = Command::new(COUPLER)
        .arg("compare")
        .args([&a, &b, &c, &plate])
        .arg("--out")
        .arg(&report)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let md = std::fs::read_to_string(report.join("compare.md")).unwrap();
    let j: Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("compare.json")).unwrap())
            .unwrap();
    let runs = j["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    assert_eq!(runs[0]["scheme"], "serial-explicit");
    assert_eq!(runs[1]["scheme"], "parallel-explicit");
    assert_eq!(runs[3]["coupled"], false);
    assert!(
        md.contains("| serial |") && md.contains("| parallel |"),
        "{md}"
    );
    // The fakes' probes (the fluid's mean displacement, the solid's force) are shared by the three
    // coupled runs: a difference row for each pair, zero between a run and its copy.
    let diffs = j["differences"].as_array().unwrap();
    let probes: Vec<&str> = diffs.iter().filter_map(|d| d["probe"].as_str()).collect();
    assert!(!probes.is_empty(), "{md}");
    for d in diffs
        .iter()
        .filter(|d| d["a"] == "serial" && d["b"] == "serial_again")
    {
        assert_eq!(d["rms"].as_f64(), Some(0.0), "{d}");
        assert!(d["points"].as_u64().unwrap() > 10, "{d}");
    }
    assert!(
        diffs
            .iter()
            .any(|d| d["a"] == "serial" && d["b"] == "parallel" && d["rms"].as_f64() > Some(0.0)),
        "serial and parallel explicit differ: {md}"
    );
    for p in &probes {
        assert!(report.join(format!("{p}.png")).exists(), "{p}.png");
    }
    // The standalone cantilever is another case, with other probes: both noted.
    let notes = j["notes"].as_array().unwrap();
    assert!(
        notes
            .iter()
            .any(|n| n.as_str().unwrap().contains("different cases")),
        "{notes:?}"
    );
    assert!(
        notes.iter().any(|n| n.as_str().unwrap().contains("tip_dy")),
        "{notes:?}"
    );
}

#[test]
fn a_missing_folder_is_a_clear_error() {
    let o = Command::new(COUPLER)
        .args(["compare", "/nonexistent/run"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/nonexistent/run/summary.json"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
