//! Checkpoint and restart of the coupled rubber gate (real solvers, coarse): a run stopped at a
//! checkpoint and continued with `coupler run --restart latest` gives bit-identical particle outputs and
//! probes to the uninterrupted run, for every coupling scheme.

use std::path::Path;
use std::process::Command;

use spillway_tests::{binary, case, pvd_files, read_summary};

fn coupler(out: &Path, extra: &[&str]) {
    coupler_every(out, "0.01", extra)
}

/// As [`coupler`], with checkpoints every `every` s. At 2.5 mm (the gate two particles thick, as the
/// GPU twins of `coupled_gpu.rs`): what a restart must reproduce, every participant's and the coupler's
/// state byte for byte, does not depend on the resolution, and at 2.5 mm the five runs of three
/// simulations each cost an eighth of what they cost at the gate tests' 1.25 mm.
fn coupler_every(out: &Path, every: &str, extra: &[&str]) {
    let o = Command::new(binary("coupler"))
        .arg("run")
        .arg(case("rubber_gate_2d.toml"))
        .arg("--out")
        .arg(out)
        .args([
            "--set",
            "fluid.dx=0.0025",
            "--set",
            "solid.dx=0.0025",
            "--checkpoint-every",
            every,
        ])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "coupler {extra:?} failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

fn same_files(a: &Path, b: &Path) {
    let read = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(
        read(a),
        read(b),
        "{} and {} differ",
        a.display(),
        b.display()
    );
}

fn restart_is_bit_identical(scheme: &str) {
    restart_with_solid_is_bit_identical(scheme, &[]);
}

fn restart_with_solid_is_bit_identical(scheme: &str, solid: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let s = format!("coupling.scheme={scheme}");
    let with = |args: &[&str]| -> Vec<String> {
        args.iter().chain(solid).map(|x| x.to_string()).collect()
    };
    let run = |out: &Path, args: &[&str]| {
        let v = with(args);
        let r: Vec<&str> = v.iter().map(String::as_str).collect();
        coupler(out, &r);
    };
    run(&a, &["--end-time", "0.02", "--set", &s]);
    run(&b, &["--end-time", "0.01", "--set", &s]);
    run(
        &b,
        &["--end-time", "0.02", "--set", &s, "--restart", "latest"],
    );
    let sb = read_summary(&b);
    assert_eq!(sb["status"], "completed", "{sb}");
    assert!(sb["restarted_from"].is_object(), "{sb}");
    for f in ["probes.csv", "fluid/probes.csv", "solid/probes.csv"] {
        same_files(&a.join(f), &b.join(f));
    }
    for pvd in ["fluid/fluid.pvd", "solid/solid.pvd"] {
        let (fa, fb) = (pvd_files(&a.join(pvd)), pvd_files(&b.join(pvd)));
        assert_eq!(fa.len(), 3, "outputs at 0, 0.01 and 0.02 s");
        assert_eq!(fa.len(), fb.len(), "no duplicate outputs");
        for (x, y) in fa.iter().zip(&fb) {
            same_files(x, y);
        }
    }
}

#[test]
fn serial_explicit_restart_is_bit_identical() {
    restart_is_bit_identical("serial-explicit");
}

#[test]
fn parallel_explicit_restart_is_bit_identical() {
    restart_is_bit_identical("parallel-explicit");
}

/// The same with the finite-element solid: its checkpoint holds the displacements its reused
/// factorization was made at, so the restarted run takes the very same Newton iterations.
#[test]
fn fem_solid_restart_is_bit_identical() {
    let fem = binary("fem-solid");
    restart_with_solid_is_bit_identical("serial-explicit", &["--solid-exe", fem.to_str().unwrap()]);
}

/// serial-implicit (window of two fluid steps, IQN-ILS): each participant's in-memory window snapshots
/// and the coupler's scheme state in its checkpoint give a restart at 2 ms the same probes, byte for
/// byte, and the same iteration count as the run to 4 ms without a stop.
#[test]
fn serial_implicit_restart_is_bit_identical() {
    implicit_restart_is_bit_identical(&[]);
}

/// The same with the finite-element solid (its window snapshots and its checkpoint's factorization
/// point).
#[test]
fn serial_implicit_restart_with_the_fem_solid_is_bit_identical() {
    let fem = binary("fem-solid");
    implicit_restart_is_bit_identical(&["--solid-exe", fem.to_str().unwrap()]);
}

fn implicit_restart_is_bit_identical(solid: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let common = [
        "--set",
        "coupling.scheme=serial-implicit",
        "--set",
        "coupling.time_window=3.125e-5",
    ];
    let with = |more: &[&'static str]| -> Vec<&str> {
        common
            .iter()
            .chain(more)
            .copied()
            .chain(solid.iter().copied())
            .collect()
    };
    coupler_every(&a, "0.002", &with(&["--end-time", "0.004"]));
    coupler_every(&b, "0.002", &with(&["--end-time", "0.002"]));
    coupler_every(
        &b,
        "0.002",
        &with(&["--end-time", "0.004", "--restart", "latest"]),
    );
    let (sa, sb) = (read_summary(&a), read_summary(&b));
    assert_eq!(sb["status"], "completed", "{sb}");
    assert_eq!(sb["restarted_from"]["window"], 64, "{sb}");
    for f in ["probes.csv", "fluid/probes.csv", "solid/probes.csv"] {
        same_files(&a.join(f), &b.join(f));
    }
    assert_eq!(
        sa["iterations"]["total"], sb["iterations"]["total"],
        "{sa} {sb}"
    );
    assert!(
        sa["iterations"]["total"].as_u64().unwrap() > sa["windows"].as_u64().unwrap(),
        "windows were iterated: {}",
        sa["iterations"]
    );
}

/// SIGTERM to the coupler mid-run, with no periodic checkpoints: the clean shutdown checkpoints every
/// participant and the coupler at the boundary it stopped at, `--restart latest` completes the run, and
/// the result is bit-identical to the uninterrupted run (merged probes).
#[test]
fn sigterm_then_restart_latest_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let base = [
        "--set",
        "fluid.dx=0.00125",
        "--set",
        "solid.dx=0.00125",
        "--end-time",
        "0.03",
    ];
    let run = |out: &Path, extra: &[&str]| {
        let mut c = Command::new(binary("coupler"));
        c.arg("run")
            .arg(case("rubber_gate_2d.toml"))
            .arg("--out")
            .arg(out)
            .args(base)
            .args(extra)
            .stderr(std::process::Stdio::piped());
        c
    };
    let o = run(&a, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let child = run(&b, &[]).spawn().unwrap();
    let t0 = std::time::Instant::now();
    while pvd_count(&b.join("solid").join("solid.pvd")) < 2 {
        assert!(t0.elapsed().as_secs() < 60, "no solid output");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "an interrupted run exits non-zero");
    assert!(
        err.contains("saved window boundary"),
        "checkpoint at the stop:\n{err}"
    );
    let s = read_summary(&b);
    assert!(
        s["status"].as_str().unwrap().starts_with("interrupted"),
        "{s}"
    );
    let o = run(&b, &["--restart", "latest"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = read_summary(&b);
    assert_eq!(s["status"], "completed", "{s}");
    let w = s["restarted_from"]["window"].as_u64().unwrap();
    assert!(w > 0, "{s}");
    for f in ["probes.csv", "fluid/probes.csv", "solid/probes.csv"] {
        same_files(&a.join(f), &b.join(f));
    }
}

fn pvd_count(pvd: &Path) -> usize {
    std::fs::read_to_string(pvd)
        .map(|t| t.matches("file=\"").count())
        .unwrap_or(0)
}
