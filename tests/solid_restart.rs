//! Checkpoint and restart of a standalone solid run (the oscillating plate at dx = 4 mm): a run stopped
//! at a checkpoint and restarted is bit-identical to the uninterrupted run (probes and particle
//! outputs); a missing, truncated, altered, foreign, other-version or other-physics checkpoint is refused
//! naming the file, without touching the outputs; SIGTERM mid-run followed by `--restart latest`
//! completes the run.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use spillway_tests::*;

const SET: [&str; 4] = ["--set", "solid.dx=0.004", "--checkpoint-every", "0.05"];

fn run(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(binary("solid-solver"))
        .args([
            "run",
            case("oscillating_plate_2d.toml").to_str().unwrap(),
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

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}

#[test]
fn restart_is_bit_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    ok(run(&a, &["--end-time", "0.1"]));
    ok(run(&b, &["--end-time", "0.05"]));
    ok(run(&b, &["--end-time", "0.1", "--restart", "latest"]));
    assert_eq!(
        read(&a.join("probes.csv")),
        read(&b.join("probes.csv")),
        "probes differ"
    );
    let (fa, fb) = (
        pvd_files(&a.join("solid.pvd")),
        pvd_files(&b.join("solid.pvd")),
    );
    assert_eq!(fa.len(), 6);
    assert_eq!(fa.len(), fb.len(), "outputs, no duplicates");
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(read(x), read(y), "{} differs", x.display());
    }
    let (sa, sb) = (read_summary(&a), read_summary(&b));
    assert_eq!(sb["status"], "completed");
    assert_eq!(sa["steps"], sb["steps"]);
    assert_eq!(sa["dt_range"], sb["dt_range"]);
    assert_eq!(sa["rotation"], sb["rotation"]);
    // the newest checkpoints of both runs hold the same state
    let last = |d: &Path| read(&d.join("checkpoints/solid_0000004200.ckpt"));
    assert_eq!(last(&a), last(&b));
}

/// Every file of `dir` but the checkpoints, with its bytes.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if p.file_name().unwrap() != "checkpoints" {
                    todo.push(p);
                }
            } else {
                v.push((p.clone(), read(&p)));
            }
        }
    }
    v.sort();
    v
}

fn refused(o: std::process::Output, words: &[&str]) {
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    for w in words {
        assert!(err.contains(w), "`{w}` not in: {err}");
    }
}

#[test]
fn bad_checkpoints_are_refused_untouched() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("c");
    ok(run(&d, &["--end-time", "0.1"]));
    let before = snapshot(&d);
    let latest = d.join("checkpoints/solid_0000004200.ckpt");
    let name = "solid_0000004200.ckpt";
    let good = read(&latest);
    let again = |extra: &[&str]| {
        let mut args = vec!["--end-time", "0.2", "--restart", "latest"];
        args.extend_from_slice(extra);
        run(&d, &args)
    };

    // Other physics.
    refused(
        again(&["--set", "solid.numerics.artificial_viscosity=0.05"]),
        &["other physics", name],
    );
    assert_eq!(snapshot(&d), before);

    // Truncated.
    std::fs::write(&latest, &good[..good.len() / 2]).unwrap();
    refused(again(&[]), &["corrupt", name]);
    assert_eq!(snapshot(&d), before);

    // One flipped byte in the particle data.
    let mut bad = good.clone();
    let k = bad.len() / 2;
    bad[k] ^= 0x40;
    std::fs::write(&latest, &bad).unwrap();
    refused(again(&[]), &["checksum", name]);
    assert_eq!(snapshot(&d), before);

    // Another format version.
    let mut other = good.clone();
    other[b"SPILLWAY-CKPT\n".len()] = 9;
    std::fs::write(&latest, &other).unwrap();
    refused(again(&[]), &["format version 9", name]);
    assert_eq!(snapshot(&d), before);

    // Another participant's checkpoint, named by path.
    std::fs::write(&latest, &good).unwrap();
    let fluid = tmp.path().join("fluid_0000000001.ckpt");
    spillway_infra::io::checkpoint::write(&fluid, "{\"participant\":\"fluid\"}", &[]).unwrap();
    refused(
        run(
            &d,
            &["--end-time", "0.2", "--restart", fluid.to_str().unwrap()],
        ),
        &["belongs to `fluid`", "fluid_0000000001.ckpt"],
    );
    assert_eq!(snapshot(&d), before);

    // Nothing left to run.
    refused(
        run(&d, &["--end-time", "0.1", "--restart", "latest"]),
        &["nothing to continue", name],
    );
    assert_eq!(snapshot(&d), before);

    // Missing.
    refused(
        run(&tmp.path().join("none"), &["--restart", "latest"]),
        &["no checkpoint"],
    );

    // The good checkpoint still continues, and a changed output interval is allowed.
    ok(again(&["--set", "output_interval=0.025"]));
    assert_eq!(read_summary(&d)["status"], "completed");
}

#[test]
fn sigterm_then_restart_latest_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s");
    let mut child = Command::new(binary("solid-solver"))
        .args([
            "run",
            case("oscillating_plate_2d.toml").to_str().unwrap(),
            "--out",
            d.to_str().unwrap(),
        ])
        .args(SET)
        .args(["--end-time", "0.6"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while std::fs::read_to_string(d.join("solid.pvd"))
        .map(|t| t.matches("<DataSet").count())
        .unwrap_or(0)
        < 5
    {
        assert!(start.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(20));
    }
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(!child.wait().unwrap().success());
    let s = read_summary(&d);
    let status = s["status"].as_str().unwrap();
    assert!(status.starts_with("interrupted"), "{status}");
    let t_stop = s["simulated_time"].as_f64().unwrap();
    assert!(t_stop < 0.6, "the run was stopped before its end: {t_stop}");
    ok(run(&d, &["--end-time", "0.6", "--restart", "latest"]));
    let s = read_summary(&d);
    assert_eq!(s["status"], "completed");
    assert!((s["simulated_time"].as_f64().unwrap() - 0.6).abs() < 1e-9);
    let files = pvd_files(&d.join("solid.pvd"));
    // the 31 scheduled outputs, plus the one written at the interruption unless it fell on one
    assert!(files.len() == 31 || files.len() == 32, "{}", files.len());
    let (_, rows) = read_probes(&d);
    assert!(
        rows.windows(2).all(|w| w[1][0] > w[0][0]),
        "probe times strictly increase: no duplicates"
    );
    assert_eq!(rows.len(), 1201, "every probe time once");
}
