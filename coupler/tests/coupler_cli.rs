//! End-to-end tests of the `coupler` binary with the fake participants (`fake-fluid`, `fake-solid`):
//! a run completes; every fault ends with a non-zero exit naming the participant and the window, no
//! participant process left and no iceoryx2 service of the run left.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const COUPLER: &str = env!("CARGO_BIN_EXE_coupler");
const FAKE_FLUID: &str = env!("CARGO_BIN_EXE_fake-fluid");
const FAKE_SOLID: &str = env!("CARGO_BIN_EXE_fake-solid");

fn case() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cases/fake_plate_2d.toml")
}

struct Outcome {
    status: ExitStatus,
    log: String,
    summary: Option<Value>,
    out: PathBuf,
    wall: Duration,
    _dir: tempfile::TempDir,
}

/// A coupler process writing its log to a file (not a pipe: nothing can block on a stray child).
struct Started {
    child: std::process::Child,
    log: PathBuf,
    out: PathBuf,
    dir: tempfile::TempDir,
    t0: Instant,
}

fn start(case: &Path, extra: &[&str]) -> Started {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let log = dir.path().join("coupler.log");
    let child = Command::new(COUPLER)
        .arg("run")
        .arg(case)
        .arg("--out")
        .arg(&out)
        .args(["--fluid-exe", FAKE_FLUID, "--solid-exe", FAKE_SOLID])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(File::create(&log).unwrap())
        .spawn()
        .unwrap();
    Started {
        child,
        log,
        out,
        dir,
        t0: Instant::now(),
    }
}

impl Started {
    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits for a log line containing `needle`.
    fn wait_log(&self, needle: &str) -> String {
        let t0 = Instant::now();
        loop {
            let l = self.log();
            if let Some(line) = l.lines().find(|l| l.contains(needle)) {
                return line.to_string();
            }
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "no `{needle}` in the log:\n{l}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The pid the coupler logged for `role`.
    fn pid(&self, role: &str) -> i32 {
        let line = self.wait_log(&format!("started the {role} (pid "));
        let rest = line.split("(pid ").nth(1).unwrap();
        rest.split(')').next().unwrap().parse().unwrap()
    }

    fn finish(mut self) -> Outcome {
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if self.t0.elapsed() > Duration::from_secs(30) {
                let _ = self.child.kill();
                panic!("the coupler did not end in 30 s:\n{}", self.log());
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let summary = std::fs::read_to_string(self.out.join("summary.json"))
            .ok()
            .map(|t| serde_json::from_str(&t).unwrap());
        Outcome {
            status,
            log: self.log(),
            summary,
            out: self.out,
            wall: self.t0.elapsed(),
            _dir: self.dir,
        }
    }
}

fn run(extra: &[&str]) -> Outcome {
    start(&case(), extra).finish()
}

fn signal(pid: i32, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} {pid}");
}

impl Outcome {
    fn summary(&self) -> &Value {
        self.summary
            .as_ref()
            .unwrap_or_else(|| panic!("no summary.json; log:\n{}", self.log))
    }

    fn status_text(&self) -> String {
        self.summary()["status"].as_str().unwrap().to_string()
    }

    /// No participant process is left and no service of the run remains.
    fn assert_clean(&self) {
        let s = self.summary();
        for role in ["fluid", "solid"] {
            if let Some(pid) = s["pids"][role].as_u64() {
                let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"));
                if let Ok(stat) = stat {
                    // The pid may have been reused by an unrelated process; a fake must not be it.
                    assert!(
                        !stat.contains("(fake-"),
                        "the {role} (pid {pid}) is still there: {stat}"
                    );
                }
            }
        }
        let run_id = s["run_id"].as_str().unwrap();
        assert_eq!(
            coupler::leftover_services(run_id),
            Vec::<String>::new(),
            "services left by run {run_id}"
        );
    }

    fn assert_failed(&self, code: i32, needles: &[&str]) {
        assert_eq!(self.status.code(), Some(code), "log:\n{}", self.log);
        let status = self.status_text();
        for n in needles {
            assert!(
                status.contains(n),
                "summary status `{status}` lacks `{n}`; log:\n{}",
                self.log
            );
            assert!(self.log.contains(n), "log lacks `{n}`:\n{}", self.log);
        }
        self.assert_clean();
        eprintln!("{:.2} s: {status}", self.wall.as_secs_f64());
    }
}

#[test]
fn serial_run_completes_with_merged_probes() {
    let o = run(&[]);
    assert!(o.status.success(), "log:\n{}", o.log);
    let s = o.summary();
    assert_eq!(s["status"], "completed");
    assert_eq!(s["windows"], 250);
    assert_eq!(s["windows_done"], 250);
    assert_eq!(s["time_window"], 4e-4);
    assert_eq!(s["fluid"]["status"], "completed");
    assert_eq!(s["solid"]["windows"], 250);
    assert_eq!(s["exit_codes"]["solid"], 0);
    // The window loop alone, start-up and finalize excluded.
    let window_loop = s["window_loop_s"].as_f64().unwrap();
    assert!(window_loop > 0.0 && window_loop < s["wall_time_s"].as_f64().unwrap());
    let probes = std::fs::read_to_string(o.out.join("probes.csv")).unwrap();
    let mut lines = probes.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,mean_disp_x,mean_disp_y,force_x,force_y"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 51, "t = 0 and every 0.002 s to 0.1 s");
    // Serial-explicit: the solid's force of window n is the fluid's answer to state n.
    for r in &rows {
        assert!((r[4] - (-2.0 * 20.0 * r[2])).abs() < 1e-5, "{r:?}");
    }
    assert!(rows.iter().any(|r| r[2].abs() > 1e-3));
    let case_toml = std::fs::read_to_string(o.out.join("case.toml")).unwrap();
    assert!(case_toml.contains("#   windows = 250"), "{case_toml}");
    o.assert_clean();
    eprintln!("completed in {:.2} s", o.wall.as_secs_f64());
}

#[test]
fn parallel_run_completes() {
    let o = run(&[
        "--set",
        "coupling.scheme=\"parallel-explicit\"",
        "--end-time",
        "0.05",
    ]);
    assert!(o.status.success(), "log:\n{}", o.log);
    let s = o.summary();
    assert_eq!(s["status"], "completed");
    assert_eq!(s["scheme"], "parallel-explicit");
    assert_eq!(s["windows_done"], 125);
    o.assert_clean();
}

/// A window that cannot converge in `max_iterations`: accepted with a warning and counted, or, with
/// `require_convergence`, the run fails naming the window and the key. One iteration at a tolerance
/// of 1e-9 cannot pass: the first guess is the constant-acceleration prediction, whose velocity misses
/// the fake solid's sinusoid by about (2 pi f dt_w)^2 / 2 = 8e-5 of it.
#[test]
fn unconverged_windows_warn_or_fail() {
    let base = [
        "--set",
        "coupling.scheme=\"serial-implicit\"",
        "--set",
        "coupling.convergence=1e-9",
        "--set",
        "coupling.max_iterations=1",
        "--end-time",
        "0.01",
    ];
    let o = run(&base);
    assert!(o.status.success(), "log:\n{}", o.log);
    let s = o.summary();
    assert_eq!(s["iterations"]["windows"], 25, "{s}");
    assert_eq!(s["iterations"]["unconverged_windows"], 25, "{s}");
    assert!(o.log.contains("warning: window 0 "), "{}", o.log);
    let strict = [&base[..], &["--set", "coupling.require_convergence=true"]].concat();
    let o = run(&strict);
    o.assert_failed(
        1,
        &[
            "window 0 (t = 0.000000 s) did not converge in 1 iterations",
            "coupling.require_convergence",
        ],
    );
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let a = start(&case(), &[]);
    let b = start(&case(), &["--set", "fake_solid.amplitude=[0.0, 0.02]"]);
    let (a, b) = (a.finish(), b.finish());
    for o in [&a, &b] {
        assert!(o.status.success(), "log:\n{}", o.log);
        o.assert_clean();
    }
    assert_ne!(a.summary()["run_id"], b.summary()["run_id"]);
    let fy = |o: &Outcome| {
        let p = std::fs::read_to_string(o.out.join("probes.csv")).unwrap();
        p.lines()
            .nth(3)
            .unwrap()
            .split(',')
            .nth(4)
            .unwrap()
            .parse::<f64>()
            .unwrap()
    };
    assert!(
        (fy(&b) / fy(&a) - 2.0).abs() < 1e-4,
        "{} {}",
        fy(&a),
        fy(&b)
    );
}

#[test]
fn solid_exit_is_reported_with_its_window() {
    let o = run(&["--set", "coupling.solid_args=[\"--fault\", \"exit-at=30\"]"]);
    o.assert_failed(
        1,
        &["the solid ended (exit code 3) in window 30 (t = 0.012000 s)"],
    );
}

#[test]
fn solid_abort_is_reported() {
    let o = run(&[
        "--set",
        "coupling.solid_args=[\"--fault\", \"abort-at=20\"]",
    ]);
    o.assert_failed(1, &["the solid ended (killed by signal 6) in window 20"]);
}

#[test]
fn kill_9_of_the_solid_mid_run() {
    let s = start(&case(), &["--end-time", "20"]);
    let pid = s.pid("solid");
    s.wait_log("5%  window");
    signal(pid, "-KILL");
    let o = s.finish();
    o.assert_failed(1, &["the solid ended (killed by signal 9) in window"]);
}

#[test]
fn kill_9_of_the_fluid_mid_run() {
    let s = start(&case(), &["--end-time", "20"]);
    let pid = s.pid("fluid");
    s.wait_log("5%  window");
    signal(pid, "-KILL");
    let o = s.finish();
    o.assert_failed(1, &["the fluid ended (killed by signal 9) in window"]);
}

#[test]
fn hang_past_the_timeout() {
    let o = run(&[
        "--set",
        "coupling.timeout=1",
        "--set",
        "coupling.solid_args=[\"--fault\", \"hang-at=20\"]",
    ]);
    o.assert_failed(
        1,
        &["no status from the solid for 1 s (coupling.timeout) in window 20"],
    );
    // The hung solid ignores SIGTERM: it was killed.
    assert_eq!(o.summary()["endings"]["solid"], "killed by signal 9");
}

#[test]
fn fluid_hang_is_blamed_on_the_fluid() {
    let o = run(&[
        "--set",
        "coupling.timeout=1",
        "--set",
        "coupling.fluid_args=[\"--fault\", \"hang-at=20\"]",
    ]);
    o.assert_failed(
        1,
        &["no status from the fluid for 1 s (coupling.timeout) in window 20"],
    );
}

/// Explicit schemes: the data goes straight from one participant to the other, so the reader notices
/// a NaN and reports it; the coupler's headline names the producer its message names.
#[test]
fn nan_names_the_side_that_sent_it() {
    let o = run(&["--set", "coupling.solid_args=[\"--fault\", \"nan-at=10\"]"]);
    o.assert_failed(
        1,
        &[
            "the solid sent a non-finite value (noticed by the fluid)",
            "the fluid failed in window 11",
            "non-finite value received from the solid",
        ],
    );
}

/// Implicit schemes: every sample passes through the coupler, which checks it before relaying, so a
/// NaN the fluid writes (fake-fluid `nan-at=10`: the x force on particle 0 in every iteration of window
/// 10; the window is 4e-4 s) is named as the fluid's, in the window it was made, and the solid never
/// reads it.
#[test]
fn implicit_relay_names_the_fluid_as_the_producer_of_a_nan() {
    for scheme in ["serial-implicit", "parallel-implicit"] {
        let scheme = format!("coupling.scheme=\"{scheme}\"");
        let o = run(&[
            "--set",
            &scheme,
            "--set",
            "coupling.fluid_args=[\"--fault\", \"nan-at=10\"]",
        ]);
        o.assert_failed(
            1,
            &["the fluid sent a non-finite force in window 10 (t = 0.004000 s), iteration 0: particle 0, x = NaN"],
        );
        // (its status may quote the coupler's Stop reason, which names the NaN, but not a read of it)
        let solid = o.summary()["solid"]["status"].to_string();
        assert!(
            !solid.contains("non-finite value received"),
            "{scheme}: solid {solid}"
        );
    }
}

#[test]
fn a_hello_that_never_comes() {
    let o = run(&[
        "--set",
        "coupling.timeout=1",
        "--set",
        "coupling.solid_args=[\"--fault\", \"no-hello\"]",
    ]);
    o.assert_failed(1, &["waiting for the hello of the solid"]);
}

#[test]
fn sigterm_to_the_coupler() {
    let s = start(&case(), &["--end-time", "20"]);
    s.wait_log("5%  window");
    signal(s.child.id() as i32, "-TERM");
    let o = s.finish();
    o.assert_failed(143, &["interrupted", "received SIGTERM in window"]);
    let solid = o.summary()["solid"]["status"].as_str().unwrap().to_string();
    assert!(
        solid.starts_with("interrupted") || solid.starts_with("stopped"),
        "{solid}"
    );
}

#[test]
fn sigint_to_the_coupler() {
    let s = start(&case(), &["--end-time", "20"]);
    s.wait_log("5%  window");
    signal(s.child.id() as i32, "-INT");
    let o = s.finish();
    o.assert_failed(130, &["received SIGINT in window"]);
}

fn bad_case(edit: impl FnOnce(String) -> String) -> (Outcome, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, edit(std::fs::read_to_string(case()).unwrap())).unwrap();
    let o = start(&p, &[]).finish();
    let out = o.out.clone();
    // Keep the case's folder until the checks are done.
    std::mem::forget(dir);
    (o, out)
}

#[test]
fn bad_cases_fail_in_check_before_anything_starts() {
    let (o, out) = bad_case(|t| t.replace("name = ", "nmae = \"x\"\nname = "));
    assert_eq!(o.status.code(), Some(2), "{}", o.log);
    assert!(
        o.log.contains("nmae") && o.log.contains("unknown key"),
        "{}",
        o.log
    );
    assert!(
        !out.exists(),
        "nothing may be written before the checks pass"
    );

    let (o, out) = bad_case(|t| t.replace("output_interval = 0.01 ", "output_interval = 0.005"));
    assert_eq!(o.status.code(), Some(2), "{}", o.log);
    assert!(
        o.log.contains("whole multiple of probe_interval"),
        "{}",
        o.log
    );
    assert!(!out.exists());

    // Errors in both participants' sections: both are reported.
    let (o, out) = bad_case(|t| {
        t.replace("dx = 0.01 ", "dx = -0.01")
            .replace("stiffness = 2.0", "stiffness = -2.0")
    });
    assert_eq!(o.status.code(), Some(2), "{}", o.log);
    assert!(o.log.contains("the solid rejects the case"), "{}", o.log);
    assert!(o.log.contains("solid.dx"), "{}", o.log);
    assert!(o.log.contains("the fluid rejects the case"), "{}", o.log);
    assert!(o.log.contains("fake_fluid.stiffness"), "{}", o.log);
    assert!(!o.log.contains("started the"), "{}", o.log);
    assert!(!out.exists());

    let (o, _) = bad_case(|t| t + "max_iterations = 10\n");
    assert_eq!(o.status.code(), Some(2), "{}", o.log);
    assert!(o.log.contains("coupling.max_iterations") && o.log.contains("implicit"));
}

#[test]
fn check_subcommand() {
    let out = Command::new(COUPLER)
        .arg("check")
        .arg(case())
        .args(["--fluid-exe", FAKE_FLUID, "--solid-exe", FAKE_SOLID])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("is valid"), "{log}");
}

fn alive(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // State after the command name: a zombie has exited (its new parent reaps it).
        Ok(stat) => {
            stat.contains("(fake-")
                && !stat
                    .rsplit(')')
                    .next()
                    .unwrap()
                    .trim_start()
                    .starts_with('Z')
        }
        Err(_) => false,
    }
}

#[test]
fn participants_exit_when_the_coupler_is_killed() {
    let s = start(&case(), &["--end-time", "20"]);
    let pids = [s.pid("fluid"), s.pid("solid")];
    let line = s.wait_log("run id ");
    let run_id = line
        .split("run id ")
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .to_string();
    s.wait_log("5%  window");
    signal(s.child.id() as i32, "-KILL");
    let o = s.finish();
    assert!(o.status.code().is_none());
    let t0 = Instant::now();
    while pids.iter().any(|p| alive(*p)) {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "participants outlived the coupler:\n{}",
            o.log
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    eprintln!(
        "participants gone {:.3} s after the coupler",
        t0.elapsed().as_secs_f64()
    );
    // The participants wrote to the coupler's log after it died: read it again.
    let log = std::fs::read_to_string(o._dir.path().join("coupler.log")).unwrap();
    assert!(log.contains("the coupler process is gone"), "{log}");
    assert_eq!(coupler::leftover_services(&run_id), Vec::<String>::new());
}
