//! Checkpoint and restart of a standalone fluid run (CPU backend): a run stopped at a checkpoint and
//! restarted is bit-identical to the uninterrupted run (probes and particles); a corrupt checkpoint or
//! one of other physics is refused without touching the outputs; SIGTERM mid-run followed by
//! `--restart latest` completes the run.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use spillway_tests::*;

const SET: [&str; 4] = ["--set", "fluid.dx=0.004", "--checkpoint-every", "0.05"];

fn run(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(binary("fluid-solver"))
        .args([
            "run",
            case("dam_break_2d.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(SET)
        .args(extra)
        .output()
        .unwrap()
}

fn ok(o: std::process::Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn restart_is_bit_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    ok(run(&a, &["--end-time", "0.2"]));
    ok(run(&b, &["--end-time", "0.1"]));
    ok(run(&b, &["--end-time", "0.2", "--restart", "latest"]));
    let read = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(
        read(&a.join("probes.csv")),
        read(&b.join("probes.csv")),
        "probes differ"
    );
    let (fa, fb) = (
        pvd_files(&a.join("fluid.pvd")),
        pvd_files(&b.join("fluid.pvd")),
    );
    assert_eq!(fa.len(), 21);
    assert_eq!(fa.len(), fb.len(), "outputs, no duplicates");
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(read(x), read(y), "{} differs", x.display());
    }
    let s = read_summary(&b);
    assert_eq!(s["status"], "completed");
    assert_eq!(s["steps"], read_summary(&a)["steps"]);
}

/// Snapshot of the files a refused restart must not touch.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = ["probes.csv", "fluid.pvd", "summary.json"]
        .iter()
        .map(|f| (f.to_string(), std::fs::read(dir.join(f)).unwrap()))
        .collect();
    v.push((
        "vtu count".into(),
        vec![std::fs::read_dir(dir.join("fluid")).unwrap().count() as u8],
    ));
    v
}

#[test]
fn corrupt_or_foreign_checkpoints_are_refused_untouched() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("c");
    ok(run(&d, &["--end-time", "0.1"]));
    let before = snapshot(&d);
    let ckpts = d.join("checkpoints");
    let latest = std::fs::read_dir(&ckpts)
        .unwrap()
        .map(|e| e.unwrap().path())
        .max()
        .unwrap();
    let good = std::fs::read(&latest).unwrap();

    // Other physics.
    let o = run(
        &d,
        &[
            "--end-time",
            "0.2",
            "--restart",
            "latest",
            "--set",
            "fluid.numerics.artificial_viscosity=0.05",
        ],
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("other physics"), "{err}");
    assert_eq!(snapshot(&d), before);

    // Truncated.
    std::fs::write(&latest, &good[..good.len() / 2]).unwrap();
    let o = run(&d, &["--end-time", "0.2", "--restart", "latest"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("corrupt") && err.contains(latest.file_name().unwrap().to_str().unwrap()),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(snapshot(&d), before);

    // One flipped byte.
    let mut bad = good.clone();
    let k = bad.len() / 2;
    bad[k] ^= 0x40;
    std::fs::write(&latest, &bad).unwrap();
    let o = run(
        &d,
        &["--end-time", "0.2", "--restart", latest.to_str().unwrap()],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("checksum"));
    assert_eq!(snapshot(&d), before);

    // Missing.
    let o = run(&tmp.path().join("none"), &["--restart", "latest"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no checkpoint"));
}

#[test]
fn sigterm_then_restart_latest_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s");
    let mut child = Command::new(binary("fluid-solver"))
        .args([
            "run",
            case("dam_break_2d.toml").to_str().unwrap(),
            "--out",
            d.to_str().unwrap(),
        ])
        .args(SET)
        .args(["--end-time", "0.3"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while std::fs::read_to_string(d.join("fluid.pvd"))
        .map(|t| t.matches("<DataSet").count())
        .unwrap_or(0)
        < 4
    {
        assert!(start.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(20));
    }
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(!child.wait().unwrap().success());
    assert!(read_summary(&d)["status"]
        .as_str()
        .unwrap()
        .starts_with("interrupted"));
    ok(run(&d, &["--end-time", "0.3", "--restart", "latest"]));
    let s = read_summary(&d);
    assert_eq!(s["status"], "completed");
    assert!((s["simulated_time"].as_f64().unwrap() - 0.3).abs() < 1e-9);
    let files = pvd_files(&d.join("fluid.pvd"));
    // the 31 scheduled outputs, plus the one written at the interruption unless it fell on one
    assert!(files.len() == 31 || files.len() == 32, "{}", files.len());
    let (_, rows) = read_probes(&d);
    assert!(
        rows.windows(2).all(|w| w[1][0] > w[0][0]),
        "probe times strictly increase: no duplicates"
    );
}
