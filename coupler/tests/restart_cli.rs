//! Checkpoint/restart of a coupled run, end to end with the fake participants: a restarted run gives
//! the same merged probes as an uninterrupted one; a restart that cannot continue is refused before
//! anything starts and leaves the output folder as it was; a run stopped by SIGTERM continues.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const COUPLER: &str = env!("CARGO_BIN_EXE_coupler");
const FAKE_FLUID: &str = env!("CARGO_BIN_EXE_fake-fluid");
const FAKE_SOLID: &str = env!("CARGO_BIN_EXE_fake-solid");
/// The case's time window, s.
const DT: f64 = 4e-4;

fn case() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cases/fake_plate_2d.toml")
}

struct Run {
    child: Child,
    log: PathBuf,
}

/// Starts `coupler run CASE --out OUT <extra>` with the fakes, logging to `log`.
fn start(out: &Path, log: &Path, extra: &[&str]) -> Run {
    let child = Command::new(COUPLER)
        .arg("run")
        .arg(case())
        .arg("--out")
        .arg(out)
        .args(["--fluid-exe", FAKE_FLUID, "--solid-exe", FAKE_SOLID])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(File::create(log).unwrap())
        .spawn()
        .unwrap();
    Run {
        child,
        log: log.to_path_buf(),
    }
}

impl Run {
    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn wait_log(&self, needle: &str) {
        let t0 = Instant::now();
        while !self.log().contains(needle) {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "no `{needle}` in the log:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn finish(mut self) -> (ExitStatus, String) {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return (s, self.log());
            }
            if t0.elapsed() > Duration::from_secs(60) {
                let _ = self.child.kill();
                panic!("the coupler did not end in 60 s:\n{}", self.log());
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

fn run(out: &Path, extra: &[&str]) -> (ExitStatus, String) {
    let log = out.with_extension(format!("log{}", rand_suffix()));
    start(out, &log, extra).finish()
}

fn rand_suffix() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos()
}

fn summary(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.clone(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

fn completed(s: ExitStatus, log: &str) {
    assert!(s.success(), "log:\n{log}");
}

/// Refused with exit 2 before anything started, the folder unchanged, the log naming `needles`.
fn refused(out: &Path, extra: &[&str], needles: &[&str]) {
    let before = snapshot(out);
    let (s, log) = run(out, extra);
    assert_eq!(s.code(), Some(2), "log:\n{log}");
    for n in needles {
        assert!(log.contains(n), "the log lacks `{n}`:\n{log}");
    }
    assert!(
        !log.contains("started the"),
        "a participant was spawned:\n{log}"
    );
    assert!(
        snapshot(out) == before,
        "the output folder changed; log:\n{log}"
    );
}

#[test]
fn a_restarted_run_matches_the_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let (full, split) = (dir.path().join("full"), dir.path().join("split"));
    let (s, log) = run(&full, &["--checkpoint-every", "0.01"]);
    completed(s, &log);
    assert!(log.contains("checkpoints every 25 windows"), "{log}");
    let (s, log) = run(
        &split,
        &["--checkpoint-every", "0.01", "--end-time", "0.05"],
    );
    completed(s, &log);
    let (s, log) = run(
        &split,
        &["--checkpoint-every", "0.01", "--restart", "latest"],
    );
    completed(s, &log);
    assert!(log.contains("restarting from window 125"), "{log}");

    let probes = |o: &Path| std::fs::read_to_string(o.join("probes.csv")).unwrap();
    assert_eq!(probes(&full), probes(&split));
    assert_eq!(
        probes(&full).lines().count(),
        52,
        "header, t = 0 and 50 rows"
    );

    let s = summary(&split);
    assert_eq!(s["status"], "completed");
    assert_eq!(s["windows"], 250);
    assert_eq!(s["windows_done"], 250);
    assert_eq!(s["probe_rows"], 51);
    let from = &s["restarted_from"];
    assert_eq!(from["window"], 125);
    assert!(
        (from["time"].as_f64().unwrap() - 0.05).abs() < 1e-12,
        "{from}"
    );
    let ck = split.join("checkpoints/coupler_0000000125.json");
    assert_eq!(from["checkpoint"], ck.display().to_string());
    assert_eq!(summary(&full)["restarted_from"], Value::Null);

    // Pruned to the newest 3, the coupler's and each participant's.
    for o in [&full, &split] {
        assert_eq!(
            names(&o.join("checkpoints")),
            [
                "coupler_0000000200.json",
                "coupler_0000000225.json",
                "coupler_0000000250.json"
            ]
        );
        for role in ["fluid", "solid"] {
            assert_eq!(
                names(&o.join(role).join("checkpoints")),
                [200, 225, 250].map(|w| format!("{role}_w{w:010}.ckpt"))
            );
        }
    }
    let c: Value = serde_json::from_str(
        &std::fs::read_to_string(split.join("checkpoints/coupler_0000000250.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(c["format"], "spillway-coupler-checkpoint");
    assert_eq!(c["version"], 1);
    assert_eq!(c["window"], 250);
    assert_eq!(c["time"], 0.1);
    assert_eq!(c["scheme"], "serial-explicit");
    assert_eq!(c["time_window"], DT);
    assert_eq!(c["checkpoint_every"], 25);
    assert_eq!(c["scheme_state"], Value::Null);
    assert_eq!(c["run_id"], s["run_id"]);
    assert!(c["case_hash"].as_str().unwrap().len() == 16);
    let case_toml = std::fs::read_to_string(split.join("case.toml")).unwrap();
    assert!(case_toml.contains("#   first_window = 125"), "{case_toml}");
}

#[test]
fn parallel_explicit_restart_matches_too() {
    let dir = tempfile::tempdir().unwrap();
    let (full, split) = (dir.path().join("full"), dir.path().join("split"));
    let par = ["--set", "coupling.scheme=\"parallel-explicit\""];
    let with = |more: &[&'static str]| -> Vec<&'static str> {
        par.iter()
            .chain(&["--checkpoint-every", "0.008"])
            .chain(more)
            .copied()
            .collect()
    };
    let (s, log) = run(&full, &with(&[]));
    completed(s, &log);
    let (s, log) = run(&split, &with(&["--end-time", "0.04"]));
    completed(s, &log);
    let (s, log) = run(&split, &with(&["--restart", "latest"]));
    completed(s, &log);
    let probes = |o: &Path| std::fs::read_to_string(o.join("probes.csv")).unwrap();
    assert_eq!(probes(&full), probes(&split));
    assert_eq!(summary(&split)["restarted_from"]["window"], 100);
}

#[test]
fn restarts_that_cannot_continue_are_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");

    // A folder that was never run: nothing is created.
    let (s, log) = run(&out, &["--restart", "latest"]);
    assert_eq!(s.code(), Some(2), "{log}");
    assert!(log.contains("no coupler checkpoint"), "{log}");
    assert!(!out.exists());

    // A run without checkpoints.
    let (s, log) = run(&out, &["--end-time", "0.02"]);
    completed(s, &log);
    refused(&out, &["--restart", "latest"], &["no coupler checkpoint"]);

    // A run with checkpoints (every 10 windows, to window 50).
    let (s, log) = run(&out, &["--end-time", "0.02", "--checkpoint-every", "0.004"]);
    completed(s, &log);
    // Nothing left to run at the same end time.
    refused(
        &out,
        &["--restart", "latest", "--end-time", "0.02"],
        &["coupler_0000000050.json", "raise --end-time"],
    );
    // Changed physics, named.
    refused(
        &out,
        &[
            "--restart",
            "latest",
            "--set",
            "coupling.scheme=\"parallel-explicit\"",
        ],
        &[
            "coupling.scheme = parallel-explicit (checkpoint: serial-explicit)",
            "case_hash",
        ],
    );
    refused(
        &out,
        &["--restart", "latest", "--set", "gravity=[0.0, -1.0]"],
        &["gravity = [0.0, -1.0] (checkpoint: default)"],
    );
    // A participant's checkpoint missing: the newest common window is taken instead; with none of
    // the solid's left, refused.
    let solid = out.join("solid/checkpoints");
    let kept = snapshot(&solid);
    std::fs::remove_dir_all(&solid).unwrap();
    std::fs::create_dir_all(&solid).unwrap();
    refused(
        &out,
        &["--restart", "latest"],
        &["no window with checkpoints of the coupler and both participants"],
    );
    for (p, bytes) in &kept {
        std::fs::write(p, bytes).unwrap();
    }
    // A corrupt coupler checkpoint, and one of another version.
    let newest = out.join("checkpoints/coupler_0000000050.json");
    let good = std::fs::read_to_string(&newest).unwrap();
    std::fs::write(&newest, "{ \"format\": \"spillway-coup").unwrap();
    refused(
        &out,
        &["--restart", "latest"],
        &["coupler_0000000050.json", "not JSON"],
    );
    std::fs::write(&newest, good.replace("\"version\": 1", "\"version\": 2")).unwrap();
    refused(
        &out,
        &["--restart", "latest"],
        &["coupler_0000000050.json", "`version` is 2"],
    );
    std::fs::write(&newest, &good).unwrap();

    // And then it continues (to window 75), naming the folder with --restart DIR.
    let (s, log) = run(
        &out,
        &["--restart", out.to_str().unwrap(), "--end-time", "0.03"],
    );
    completed(s, &log);
    assert_eq!(summary(&out)["restarted_from"]["window"], 50);
    assert_eq!(summary(&out)["windows_done"], 75);
}

#[test]
fn sigterm_mid_run_then_restart_latest_completes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let r = start(
        &out,
        &dir.path().join("first.log"),
        &["--end-time", "20", "--checkpoint-every", "0.02"],
    );
    r.wait_log("checkpoint of window 100 ");
    let ok = Command::new("kill")
        .args(["-TERM", &r.child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok);
    let (s, log) = r.finish();
    assert_eq!(s.code(), Some(143), "{log}");
    assert!(summary(&out)["status"]
        .as_str()
        .unwrap()
        .starts_with("interrupted"));
    let w: u64 = names(&out.join("checkpoints"))
        .last()
        .unwrap()
        .trim_start_matches("coupler_")
        .trim_end_matches(".json")
        .parse()
        .unwrap();
    // the clean shutdown checkpointed the boundary it stopped at (beyond the periodic ones)
    assert!(w >= 100, "{w}");
    assert!(
        log.contains(&format!("saved window boundary {w} ")),
        "no checkpoint at the stop:\n{log}"
    );
    let end = format!("{:?}", (w + 130) as f64 * DT);
    let (s, log) = run(
        &out,
        &[
            "--end-time",
            &end,
            "--checkpoint-every",
            "0.02",
            "--restart",
            "latest",
        ],
    );
    completed(s, &log);
    let sm = summary(&out);
    assert_eq!(sm["status"], "completed");
    assert_eq!(sm["restarted_from"]["window"], w);
    assert_eq!(sm["windows_done"], w + 130);
    // The participants continued their probe files without duplicates or gaps.
    for f in ["fluid/probes.csv", "solid/probes.csv", "probes.csv"] {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        let ts: Vec<f64> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect();
        assert_eq!(ts.len() as u64, 1 + (w + 130) / 5, "{f}");
        for (i, t) in ts.iter().enumerate() {
            assert!((t - i as f64 * 5.0 * DT).abs() < 1e-9, "{f}: row {i}: {t}");
        }
    }
}

/// The implicit schemes: the coupler's checkpoint carries the scheme's state (the accelerator's
/// memory, the window's start state, the iteration counts), so a run to 0.05 s restarted to 0.1 s
/// gives the same probes byte for byte and the same iteration count as the uninterrupted run.
#[test]
fn implicit_restart_matches_the_uninterrupted_one() {
    for scheme in ["serial-implicit", "parallel-implicit"] {
        let dir = tempfile::tempdir().unwrap();
        let (full, split) = (dir.path().join("full"), dir.path().join("split"));
        let set = format!("coupling.scheme=\"{scheme}\"");
        let with = |more: &[&str]| -> Vec<String> {
            ["--set", &set, "--checkpoint-every", "0.01"]
                .iter()
                .chain(more)
                .map(|s| s.to_string())
                .collect()
        };
        fn args(v: &[String]) -> Vec<&str> {
            v.iter().map(String::as_str).collect()
        }
        let a = with(&[]);
        let (s, log) = run(&full, &args(&a));
        completed(s, &log);
        let a = with(&["--end-time", "0.05"]);
        let (s, log) = run(&split, &args(&a));
        completed(s, &log);
        let a = with(&["--restart", "latest"]);
        let (s, log) = run(&split, &args(&a));
        completed(s, &log);
        let probes = |o: &Path| std::fs::read_to_string(o.join("probes.csv")).unwrap();
        assert_eq!(probes(&full), probes(&split), "{scheme}");
        let (f, s) = (summary(&full), summary(&split));
        assert_eq!(s["restarted_from"]["window"], 125, "{scheme}");
        // the iteration statistics continue from the checkpoint: the same totals
        assert_eq!(f["iterations"]["windows"], 250, "{scheme}: {f}");
        assert_eq!(
            f["iterations"]["total"], s["iterations"]["total"],
            "{scheme}"
        );
        assert_eq!(f["iterations"]["max"], s["iterations"]["max"], "{scheme}");
        // the fake solid's motion is prescribed: every window converges
        assert_eq!(f["iterations"]["unconverged_windows"], 0, "{scheme}: {f}");
        let c: Value = serde_json::from_str(
            &std::fs::read_to_string(split.join("checkpoints/coupler_0000000250.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(c["scheme_state"]["window"], 250, "{scheme}");
        assert_eq!(c["scheme_state"]["scheme"], scheme);
    }
}
