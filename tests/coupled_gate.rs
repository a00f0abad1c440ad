//! The coupled rubber gate (Antoci et al. 2007) with the real solvers as separate processes, at a
//! coarse resolution: the gate's free end against the experiment, and a participant killed mid-run.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use spillway_tests::{binary, case, pvd_files, read_summary, rms_vs_experiment, shared_run};

/// The coarse resolution of CI: 1.25 mm, the gate 4 particles thick (the validation runs 1 mm).
const COARSE: [&str; 4] = ["--set", "fluid.dx=0.00125", "--set", "solid.dx=0.00125"];

fn coupler(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(binary("coupler"));
    c.arg("run")
        .arg(case("rubber_gate_2d.toml"))
        .arg("--out")
        .arg(out)
        .args(COARSE)
        .args(extra);
    c
}

/// The coarse gate, serial-explicit at the fluid's step, to 0.2 s: one run per test process, shared by
/// the tests that assert on it (here and `coupled_implicit.rs`, which reads its first 0.044 s).
pub(crate) fn coarse_explicit_gate() -> PathBuf {
    shared_run("coarse-explicit-gate", |out| {
        let o = coupler(out, &["--end-time", "0.2"]).output().unwrap();
        assert!(
            o.status.success(),
            "coupler failed ({}):\n{}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
    })
}

/// Source: Antoci, Gallati & Sibilla 2007, the experiment's gate-tip displacement (digitised, in
/// cases/reference/). Issue 4's bound for the coarse CI run to 0.2 s: RMS error of dx below 8 mm.
#[test]
fn coarse_gate_follows_the_experiment() {
    let out = coarse_explicit_gate();
    let s = read_summary(&out);
    assert_eq!(s["status"], "completed", "{s}");
    let left = coupler::leftover_services(s["run_id"].as_str().unwrap());
    assert!(left.is_empty(), "services left behind: {left:?}");
    let solid = read_summary(&out.join("solid"));
    let fluid = read_summary(&out.join("fluid"));
    let rms_dx = rms_vs_experiment(&solid, "gate_tip_dx");
    let rms_dy = rms_vs_experiment(&solid, "gate_tip_dy");
    eprintln!("coarse gate to 0.2 s: RMS dx {rms_dx:.4e} m, dy {rms_dy:.4e} m");
    assert!(rms_dx < 8e-3, "RMS error of dx {rms_dx} m (bound 8 mm)");
    // every fluid particle is still in the tank (mass conservation of the fluid side)
    assert_eq!(fluid["particles_outside_domain"], 0, "{fluid}");
    // both series open in ParaView: complete PVDs whose files exist
    assert!(pvd_files(&out.join("fluid").join("fluid.pvd")).len() >= 20);
    assert!(pvd_files(&out.join("solid").join("solid.pvd")).len() >= 20);
    let merged = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    let header = merged.lines().next().unwrap();
    assert!(
        header.contains("gate_tip_dx") && header.contains("f_gate_x"),
        "{header}"
    );
    // both sides sampled the same times: no one-sided rows
    assert_eq!(s["probe_rows_one_sided"]["fluid_only"], 0, "{s}");
    assert_eq!(s["probe_rows_one_sided"]["solid_only"], 0, "{s}");
    // the pid files name processes that are gone: they go with them
    for role in ["fluid", "solid"] {
        assert!(!out.join(format!("{role}.pid")).exists(), "{role}.pid left");
    }
}

/// The same coupled case with the finite-element solid in the solid's place
/// (`--solid-exe fem-solid`, the case unchanged): the swap runs, cleans up, and meets the same bound
/// against the experiment (Antoci et al. 2007; RMS error of dx below 8 mm to 0.2 s); the solid's share of
/// the run is reported.
#[test]
fn coarse_gate_with_the_finite_element_solid() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gate_fem");
    let fem = binary("fem-solid");
    let o = coupler(
        &out,
        &["--end-time", "0.2", "--solid-exe", fem.to_str().unwrap()],
    )
    .output()
    .unwrap();
    assert!(
        o.status.success(),
        "coupler failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let s = read_summary(&out);
    assert_eq!(s["status"], "completed", "{s}");
    let left = coupler::leftover_services(s["run_id"].as_str().unwrap());
    assert!(left.is_empty(), "services left behind: {left:?}");
    let solid = read_summary(&out.join("solid"));
    assert!(
        solid["solver"].as_str().unwrap().starts_with("fem-solid"),
        "{solid}"
    );
    let rms_dx = rms_vs_experiment(&solid, "gate_tip_dx");
    let rms_dy = rms_vs_experiment(&solid, "gate_tip_dy");
    eprintln!(
        "coarse gate with fem-solid to 0.2 s: RMS dx {rms_dx:.4e} m, dy {rms_dy:.4e} m; solid compute {:.2} s of {:.2} s",
        solid["coupling"]["compute_s"], s["wall_time_s"]
    );
    assert!(rms_dx < 8e-3, "RMS error of dx {rms_dx} m (bound 8 mm)");
    assert!(pvd_files(&out.join("solid").join("solid.pvd")).len() >= 20);
}

/// kill -9 of the solid participant mid-run: the coupler stops the fluid, names the solid, exits
/// non-zero, leaves no process behind, and the fluid's PVD stays readable.
#[test]
fn killed_solid_stops_the_run_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gate");
    let child = coupler(&out, &["--end-time", "0.2"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // wait until the solid has written a few outputs, then kill it
    let solid_pid = wait_for_pid(&out, "solid", Duration::from_secs(60));
    let fluid_pid = wait_for_pid(&out, "fluid", Duration::from_secs(60));
    let t0 = Instant::now();
    while pvd_count(&out.join("solid").join("solid.pvd")) < 3 {
        assert!(t0.elapsed() < Duration::from_secs(60), "no solid outputs");
        std::thread::sleep(Duration::from_millis(50));
    }
    Command::new("kill")
        .args(["-9", &solid_pid.to_string()])
        .status()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "coupler succeeded after a kill -9");
    assert!(
        err.contains("solid"),
        "message names the participant:\n{err}"
    );
    assert!(err.contains("window"), "message names the window:\n{err}");
    for pid in [solid_pid, fluid_pid] {
        assert!(!alive(pid), "participant {pid} left running");
    }
    for role in ["fluid", "solid"] {
        assert!(!out.join(format!("{role}.pid")).exists(), "{role}.pid left");
    }
    // the fluid's series is still a valid PVD with existing files
    assert!(!pvd_files(&out.join("fluid").join("fluid.pvd")).is_empty());
    // the run's shared-memory services are gone
    let s = read_summary(&out);
    let run_id = s["run_id"].as_str().expect("run_id in summary.json");
    assert!(s["status"].as_str().unwrap().starts_with("failed"), "{s}");
    let left = coupler::leftover_services(run_id);
    assert!(left.is_empty(), "services left behind: {left:?}");
}

/// The pid a participant wrote into its summary or, while running, the coupler's record of it.
fn wait_for_pid(out: &Path, role: &str, timeout: Duration) -> u32 {
    let file = out.join(format!("{role}.pid"));
    let t0 = Instant::now();
    loop {
        if let Ok(s) = std::fs::read_to_string(&file) {
            if let Ok(p) = s.trim().parse() {
                return p;
            }
        }
        assert!(t0.elapsed() < timeout, "{} never appeared", file.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn pvd_count(pvd: &Path) -> usize {
    std::fs::read_to_string(pvd)
        .map(|t| t.matches("file=\"").count())
        .unwrap_or(0)
}

/// Whether `pid` is a live (non-zombie) process.
fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s.contains(") Z "),
        Err(_) => false,
    }
}
