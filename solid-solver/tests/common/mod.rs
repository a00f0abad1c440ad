//! Helpers of the end-to-end tests: run the real `solid-solver` binary on a case of `cases/` and read
//! its outputs.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// A case file of the workspace's `cases/`.
pub fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .join("cases")
        .join(name)
}

/// Runs `solid-solver run CASE --out DIR args...`, asserting success; returns `summary.json`.
pub fn run_case(case_name: &str, out: &Path, args: &[&str]) -> serde_json::Value {
    let r = Command::new(env!("CARGO_BIN_EXE_solid-solver"))
        .arg("run")
        .arg(case(case_name))
        .arg("--out")
        .arg(out)
        .args(args)
        .output()
        .expect("spawn solid-solver");
    assert!(
        r.status.success(),
        "solid-solver failed ({}):\n{}",
        r.status,
        String::from_utf8_lossy(&r.stderr)
    );
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).unwrap()
}

/// `probes.csv` as (header, rows).
pub fn read_probes(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("probes.csv")).expect("probes.csv");
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}
