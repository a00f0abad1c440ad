//! Helpers of the end-to-end tests: find the workspace's binaries and cases, run them, read outputs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// A case file of `cases/`.
pub fn case(name: &str) -> PathBuf {
    root().join("cases").join(name)
}

/// A binary of the workspace, from the target folder this test was built into (cargo builds the
/// binaries of every package with integration tests before running any test).
pub fn binary(name: &str) -> PathBuf {
    let bin = profile_dir().join(name);
    assert!(
        bin.exists(),
        "{} not built: run the tests with `cargo test --release --workspace`",
        bin.display()
    );
    bin
}

/// `target/<profile>`, the folder of this test's executable's `deps/`.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>")
        .to_path_buf()
}

/// Runs `bin args...`, asserting success, returning the output.
pub fn run_ok(bin: &str, args: &[&str]) -> Output {
    let out = Command::new(binary(bin))
        .args(args)
        .output()
        .expect("spawn");
    assert!(
        out.status.success(),
        "{bin} {args:?} failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A column of a reference file of `cases/reference/` (`#` source lines, a header, rows of numbers)
/// with its first column (the times), in the file's units.
pub fn reference_column(file: &str, name: &str) -> (Vec<f64>, Vec<f64>) {
    let path = root().join("cases/reference").join(file);
    let text = std::fs::read_to_string(&path).expect("reference file");
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == name).expect("column");
    lines
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            (c[0], c[k])
        })
        .unzip()
}

/// Linear interpolation of `(t, v)` (times increasing) at `x`, clamped to the ends.
pub fn interpolate(t: &[f64], v: &[f64], x: f64) -> f64 {
    let k = t.partition_point(|&s| s < x).clamp(1, t.len() - 1);
    let w = ((x - t[k - 1]) / (t[k] - t[k - 1])).clamp(0.0, 1.0);
    v[k - 1] + w * (v[k] - v[k - 1])
}

/// RMS of a simulated series `(ts, vs)` against a reference `(te, ve)` at the reference's points with
/// `lo <= t <= hi`, the simulation interpolated linearly.
pub fn rms_against(te: &[f64], ve: &[f64], ts: &[f64], vs: &[f64], lo: f64, hi: f64) -> f64 {
    let d: Vec<f64> = te
        .iter()
        .zip(ve)
        .filter(|(t, _)| (lo..=hi).contains(*t))
        .map(|(t, v)| interpolate(ts, vs, *t) - v)
        .collect();
    assert!(!d.is_empty(), "no reference point in [{lo}, {hi}]");
    (d.iter().map(|e| e * e).sum::<f64>() / d.len() as f64).sqrt()
}

/// A column of `probes.csv` by name.
pub fn probe_column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let k = header.iter().position(|h| h == name).expect("probe column");
    rows.iter().map(|r| r[k]).collect()
}

/// `probes.csv` as (header, rows).
pub fn read_probes(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("probes.csv")).expect("probes.csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

/// `summary.json`.
pub fn read_summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary.json"))
        .unwrap()
}

/// The `.vtu` files a `.pvd` lists, in order, checking each exists.
pub fn pvd_files(pvd: &Path) -> Vec<PathBuf> {
    let text = std::fs::read_to_string(pvd).expect("pvd");
    assert!(text.trim_end().ends_with("</VTKFile>"), "pvd is complete");
    text.split("file=\"")
        .skip(1)
        .map(|s| {
            let f = pvd.parent().unwrap().join(s.split('"').next().unwrap());
            assert!(f.exists(), "{} listed but missing", f.display());
            f
        })
        .collect()
}

/// The comparison of `probe` with the experiment (the reference whose label says "experiment") in a
/// participant's summary (`probe_errors`): `rms_abs_error`, `points`, ...
pub fn experiment_comparison(summary: &serde_json::Value, probe: &str) -> serde_json::Value {
    let errs = &summary["probe_errors"][probe];
    errs.as_array()
        .and_then(|a| {
            a.iter()
                .find(|e| e["reference"].as_str().unwrap_or("").contains("experiment"))
        })
        .unwrap_or_else(|| panic!("no experiment comparison for {probe}: {errs}"))
        .clone()
}

/// The RMS error of `probe` against the experiment, in the probe's unit.
pub fn rms_vs_experiment(summary: &serde_json::Value, probe: &str) -> f64 {
    experiment_comparison(summary, probe)["rms_abs_error"]
        .as_f64()
        .unwrap()
}

/// Mean of column `k` over the rows with `t >= t0`.
pub fn mean_after(rows: &[Vec<f64>], k: usize, t0: f64) -> f64 {
    let v: Vec<f64> = rows.iter().filter(|r| r[0] >= t0).map(|r| r[k]).collect();
    assert!(v.len() > 20, "too few samples after {t0} s");
    v.iter().sum::<f64>() / v.len() as f64
}

/// Whether the GPU backend starts here (a GPU adapter, or lavapipe); without one the GPU tests print
/// `SKIPPED` and return, except under `SPILLWAY_REQUIRE_GPU=1` (CI), where this panics.
pub fn gpu_ready() -> bool {
    let o = Command::new(binary("fluid-solver"))
        .current_dir(root())
        .args([
            "bench",
            "--backend",
            "gpu",
            "--sizes-2d",
            "400",
            "--sizes-3d",
            "--steps",
            "1",
            "--warmup",
            "0",
        ])
        .output()
        .unwrap();
    if o.status.success() {
        return true;
    }
    let err = String::from_utf8_lossy(&o.stderr);
    if std::env::var("SPILLWAY_REQUIRE_GPU").as_deref() == Ok("1") {
        panic!("SPILLWAY_REQUIRE_GPU=1 but the GPU backend does not start:\n{err}");
    }
    eprintln!("SKIPPED: no GPU adapter ({})", err.trim());
    false
}

/// Runs `bin args`, asserting a refusal: exit code 2, no panic, every `want` in its message; returns
/// the message.
pub fn assert_refused(bin: &str, args: &[&str], want: &[&str]) -> String {
    let o = Command::new(binary(bin)).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for w in want {
        assert!(err.contains(w), "missing `{w}` in:\n{err}");
    }
    err
}

/// The output folder of a run several tests assert on, made once per test process: the first test to
/// ask runs `run` into the folder (the others asking meanwhile wait for it), later ones get the folder
/// as it is. The folders live in `target/tmp/shared-runs-<pid>/<name>`; those of test processes no
/// longer alive are removed when the first is made.
pub fn shared_run(name: &str, run: impl FnOnce(&Path)) -> PathBuf {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    static RUNS: OnceLock<Mutex<HashMap<String, Arc<OnceLock<PathBuf>>>>> = OnceLock::new();
    let cell = RUNS
        .get_or_init(Default::default)
        .lock()
        .unwrap()
        .entry(name.to_string())
        .or_default()
        .clone();
    cell.get_or_init(|| {
        let out = shared_runs_dir().join(name);
        let _ = std::fs::remove_dir_all(&out);
        run(&out);
        out
    })
    .clone()
}

/// This test process's folder of shared runs (see [`shared_run`]), made on first use.
fn shared_runs_dir() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let tmp = profile_dir().parent().expect("target").join("tmp");
        let prefix = "shared-runs-";
        let procfs = Path::new("/proc/self").exists();
        for e in std::fs::read_dir(&tmp).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let dead = name
                .strip_prefix(prefix)
                .and_then(|p| p.parse::<u32>().ok())
                .is_some_and(|p| !Path::new("/proc").join(p.to_string()).exists());
            if dead && procfs {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        let dir = tmp.join(format!("{prefix}{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("target/tmp");
        dir
    })
    .clone()
}
