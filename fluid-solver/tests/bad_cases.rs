//! A bad case is refused before any stepping, with every error at once, each naming the file, the key
//! and the line, and nothing panics or gets written. One test per kind of mistake.

use std::path::Path;
use std::process::Command;

const GOOD: &str = r#"name = "bad"
dimension = 2
end_time = 0.01
output_interval = 0.01

[fluid]
dx = 0.01
density = 1000.0

[[fluid.blocks]]
min = [0.0, 0.0]
max = [0.1, 0.1]

[[fluid.walls]]
min = [0.0, 0.0]
max = [0.3, 0.2]
"#;

/// Runs `fluid-solver run` on `text` and returns (exit code, stderr); asserts that nothing panicked and
/// that no output folder was created.
fn refuse(text: &str, extra: &[&str]) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(&case, text).unwrap();
    let out = dir.path().join("out");
    let result = Command::new(env!("CARGO_BIN_EXE_fluid-solver"))
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr).to_string();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!out.exists(), "a refused case must not create outputs");
    assert!(
        stderr.contains(&case.display().to_string()),
        "names the file: {stderr}"
    );
    (result.status.code().unwrap_or(-1), stderr)
}

fn with(replace: &str, by: &str) -> String {
    assert!(GOOD.contains(replace), "{replace}");
    GOOD.replacen(replace, by, 1)
}

#[test]
fn the_good_case_is_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(&case, GOOD).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_fluid-solver"))
        .arg("check")
        .arg(&case)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("fluid particles    100"), "{text}");
}

#[test]
fn unknown_key_gets_a_hint_and_line() {
    let (code, err) = refuse(&with("density = 1000.0", "desnity = 1000.0"), &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("case.toml:8:1: key `fluid.desnity`: unknown key; did you mean `density`?"),
        "{err}"
    );
}

#[test]
fn missing_key_is_named() {
    let (code, err) = refuse(&with("end_time = 0.01\n", ""), &[]);
    assert_eq!(code, 2);
    assert!(err.contains("key `end_time`: missing key"), "{err}");
}

#[test]
fn wrong_type_is_named() {
    let (code, err) = refuse(&with("dx = 0.01", "dx = \"fine\""), &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("case.toml:7:6: key `fluid.dx`: expected a number, found a string"),
        "{err}"
    );
}

#[test]
fn non_positive_dx_is_refused() {
    let (code, err) = refuse(&with("dx = 0.01", "dx = -0.01"), &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("key `fluid.dx`: must be a positive number (in m), got -0.01"),
        "{err}"
    );
}

#[test]
fn non_positive_density_is_refused() {
    let (code, err) = refuse(&with("density = 1000.0", "density = 0.0"), &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("key `fluid.density`: must be a positive number"),
        "{err}"
    );
}

#[test]
fn non_positive_end_time_is_refused() {
    let (code, err) = refuse(GOOD, &["--end-time", "-1"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--set end_time=-1: key `end_time`: must be a positive number (in s)"),
        "{err}"
    );
}

#[test]
fn block_outside_the_domain_is_refused() {
    let text = with(
        "[[fluid.blocks]]",
        "[fluid.domain]\nmin = [0.0, 0.0]\nmax = [0.05, 0.3]\n\n[[fluid.blocks]]",
    );
    let (code, err) = refuse(&text, &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("key `fluid.blocks[0]`: lies (partly) outside fluid.domain"),
        "{err}"
    );
}

#[test]
fn block_overlapping_a_wall_is_refused() {
    let (code, err) = refuse(
        &with(
            "min = [0.0, 0.0]\nmax = [0.1, 0.1]",
            "min = [-0.02, 0.0]\nmax = [0.1, 0.1]",
        ),
        &[],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("key `fluid.blocks[0]`: overlaps the wall particles of fluid.walls[0]"),
        "{err}"
    );
}

#[test]
fn zero_fluid_particles_is_refused() {
    let (code, err) = refuse(&with("max = [0.1, 0.1]", "max = [0.1, 0.005]"), &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("key `fluid.blocks[0]`: holds no particle at dx = 0.01"),
        "{err}"
    );
}

#[test]
fn every_error_is_reported_at_once() {
    let text = with("dx = 0.01", "dx = 0.0\nviscosty = 1e-6")
        .replace("end_time = 0.01", "end_time = -2.0")
        .replace("name = \"bad\"", "name = \"bad\"\ncolour = \"blue\"");
    let (code, err) = refuse(&text, &["--set", "fluid.numerics.density=sumation"]);
    assert_eq!(code, 2);
    for key in [
        "`colour`",
        "`end_time`",
        "`fluid.dx`",
        "`fluid.viscosty`",
        "`fluid.numerics.density`",
    ] {
        assert!(err.contains(key), "{key} missing from: {err}");
    }
    assert!(err.contains("5 errors"), "{err}");
}

#[test]
fn a_missing_file_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_fluid-solver"))
        .args(["check", "no/such/case.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no/such/case.toml") && err.contains("cannot read the case file"),
        "{err}"
    );
    assert!(!Path::new("results/bad").exists());
}
