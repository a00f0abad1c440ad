//! A bad solid case is refused before any stepping (exit code 2), with every error at once, each naming
//! the file, the key and its line; nothing panics and no output is written. Material input first: exactly
//! one pair of moduli, `nu` in (-1, 0.5), moduli positive.

use std::process::Command;

const GOOD: &str = r#"name = "bad"
dimension = 2
end_time = 0.001
output_interval = 0.001
gravity = [0.0, 0.0]

[solid]
dx = 0.005
density = 1000.0
youngs_modulus = 2.0e6
poisson_ratio = 0.3975

[[solid.blocks]]
min = [0.0, 0.0]
max = [0.1, 0.02]

[[solid.clamps]]
min = [0.0, 0.0]
max = [0.02, 0.02]
"#;

/// Runs `solid-solver run` on `text`; returns (exit code, stderr), asserting no panic, no output folder
/// and that the file is named.
fn refuse(text: &str) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(&case, text).unwrap();
    let out = dir.path().join("out");
    let r = Command::new(env!("CARGO_BIN_EXE_solid-solver"))
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr).to_string();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!out.exists(), "a refused case must not create outputs");
    assert!(
        stderr.contains(&case.display().to_string()),
        "names the file: {stderr}"
    );
    (r.status.code().unwrap_or(-1), stderr)
}

fn with(replace: &str, by: &str) -> String {
    assert!(GOOD.contains(replace), "{replace}");
    GOOD.replacen(replace, by, 1)
}

/// The line (1-based) of the first line of `text` that starts with `prefix`.
fn line_of(text: &str, prefix: &str) -> usize {
    text.lines().position(|l| l.starts_with(prefix)).unwrap() + 1
}

#[test]
fn the_good_case_runs() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(&case, GOOD).unwrap();
    let out = dir.path().join("out");
    let r = Command::new(env!("CARGO_BIN_EXE_solid-solver"))
        .args([
            "run".as_ref(),
            case.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for f in [
        "case.toml",
        "solid.pvd",
        "probes.csv",
        "summary.json",
        "solid/solid_00000.vtu",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
}

#[test]
fn poisson_ratio_out_of_range_is_located() {
    for nu in ["0.5", "0.7", "-1.0"] {
        let text = with("poisson_ratio = 0.3975", &format!("poisson_ratio = {nu}"));
        let (code, err) = refuse(&text);
        assert_eq!(code, 2, "{err}");
        let line = line_of(&text, "poisson_ratio");
        assert!(err.contains(&format!(":{line}:")), "line {line}: {err}");
        assert!(err.contains("solid.poisson_ratio"), "{err}");
        assert!(err.contains("(-1, 0.5)"), "{err}");
    }
}

#[test]
fn both_pairs_of_moduli_are_refused() {
    let text = with(
        "poisson_ratio = 0.3975",
        "poisson_ratio = 0.3975\nbulk_modulus = 3.0e6\nshear_modulus = 7.0e5",
    );
    let (code, err) = refuse(&text);
    assert_eq!(code, 2);
    assert!(err.contains("solid.bulk_modulus"), "{err}");
    assert!(err.contains("exactly one pair"), "{err}");
    assert!(
        err.contains(&format!(":{}:", line_of(&text, "bulk_modulus"))),
        "{err}"
    );
}

#[test]
fn half_a_pair_names_the_missing_key() {
    let (code, err) = refuse(&with("poisson_ratio = 0.3975\n", ""));
    assert_eq!(code, 2);
    assert!(
        err.contains("solid.poisson_ratio") && err.contains("missing"),
        "{err}"
    );
    let text = with(
        "youngs_modulus = 2.0e6\npoisson_ratio = 0.3975",
        "shear_modulus = 7.0e5",
    );
    let (code, err) = refuse(&text);
    assert_eq!(code, 2);
    assert!(
        err.contains("solid.bulk_modulus") && err.contains("missing"),
        "{err}"
    );
    let (code, err) = refuse(&with("youngs_modulus = 2.0e6\npoisson_ratio = 0.3975", ""));
    assert_eq!(code, 2);
    assert!(err.contains("needs moduli"), "{err}");
}

#[test]
fn non_positive_moduli_are_located() {
    let text = with(
        "youngs_modulus = 2.0e6\npoisson_ratio = 0.3975",
        "bulk_modulus = -3.0e6\nshear_modulus = 0.0",
    );
    let (code, err) = refuse(&text);
    assert_eq!(code, 2);
    for key in ["bulk_modulus", "shear_modulus"] {
        assert!(err.contains(&format!("solid.{key}")), "{key}: {err}");
        assert!(
            err.contains(&format!(":{}:", line_of(&text, key))),
            "{key}: {err}"
        );
    }
    let (_, err) = refuse(&with("youngs_modulus = 2.0e6", "youngs_modulus = -1.0"));
    assert!(
        err.contains("solid.youngs_modulus") && err.contains("positive"),
        "{err}"
    );
}

/// Several mistakes at once are all listed, in one message.
#[test]
fn every_error_at_once() {
    let text = with(
        "poisson_ratio = 0.3975",
        "poisson_ratio = 0.6\nyoungs_modulu = 1.0",
    )
    .replace("dx = 0.005", "dx = -0.005")
    .replace("end_time = 0.001", "end_time = 0.0");
    let (code, err) = refuse(&text);
    assert_eq!(code, 2);
    for k in [
        "solid.poisson_ratio",
        "solid.dx",
        "end_time",
        "youngs_modulu",
    ] {
        assert!(err.contains(k), "{k}: {err}");
    }
    assert!(err.contains("4 errors"), "{err}");
}

/// `solid-solver check` refuses the same way.
#[test]
fn check_refuses_too() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    std::fs::write(&case, with("poisson_ratio = 0.3975", "poisson_ratio = 0.5")).unwrap();
    let r = Command::new(env!("CARGO_BIN_EXE_solid-solver"))
        .arg("check")
        .arg(&case)
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("solid.poisson_ratio"));
}
