//! `fake-fluid`: a test/echo fluid participant. It reads the solid's interface state and answers with a
//! spring force `F_i = -k (x_i - x_i(0))` per interface particle, so the coupler can be tested end to
//! end without the real fluid solver.
//!
//! Case keys: `[fake_fluid]` `stiffness` (k, N/m per particle, default 1) and `stable_dt` (its window
//! suggestion in the hello, s, default 1e-3). `probes.csv`: `t,mean_disp_x,mean_disp_y(,mean_disp_z)`,
//! the mean displacement of the state it answered (at t = 0 the initial state, at the end of window n
//! the state read in window n). So in serial-explicit the solid's `force_x` equals
//! `-k N mean_disp_x` row by row.

#[path = "../app/fake_common.rs"]
#[allow(dead_code)]
mod fake_common;

use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use coupler::{Command, Hello, InterfaceError, Participant, Role, Scheme, WindowState};
use fake_common::{
    fake_main, finish, probe_due, probe_file, read_checkpoint, term_flag, terminated,
    write_checkpoint, write_summary, FakeCase, Fault,
};
use serde::de::IgnoredAny;
use serde::Deserialize;
use serde_json::json;
use spillway_infra::case::{check_header, CaseError};
use spillway_infra::io::probes_csv::ProbeCsv;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FakeFluidSection {
    stiffness: Option<f64>,
    stable_dt: Option<f64>,
}

type Case = FakeCase<IgnoredAny, IgnoredAny, FakeFluidSection>;

struct Setup {
    dim: usize,
    stiffness: f64,
    stable_dt: f64,
}

fn setup(path: &Path, set: &[String]) -> Result<Setup, CaseError> {
    let loaded = spillway_infra::case::load::<Case>(path, set)?;
    let mut ck = loaded.checker;
    let c = loaded.case;
    check_header(
        &mut ck,
        &c.name,
        c.dimension,
        c.end_time,
        c.output_interval,
        c.probe_interval,
        c.gravity.as_deref(),
    );
    let ff = c.fake_fluid.unwrap_or(FakeFluidSection {
        stiffness: None,
        stable_dt: None,
    });
    let stiffness = ff.stiffness.unwrap_or(1.0);
    ck.non_negative("fake_fluid.stiffness", stiffness, "N/m");
    let stable_dt = ff.stable_dt.unwrap_or(1e-3);
    ck.positive("fake_fluid.stable_dt", stable_dt, "s");
    ck.finish()?;
    Ok(Setup {
        dim: c.dimension as usize,
        stiffness,
        stable_dt,
    })
}

const WHO: &str = "fake-fluid";

fn main() -> ExitCode {
    fake_main(WHO, setup, |_: &Setup| String::new(), participate)
}

fn participate(
    s: &Setup,
    run_id: &str,
    out: &Path,
    fault: Option<Fault>,
    restart: Option<&Path>,
) -> ExitCode {
    Fault::before_hello(fault, WHO);
    let term = term_flag();
    let started = Instant::now();
    let hello = Hello {
        role: Role::Fluid,
        dimension: s.dim as u32,
        interface_count: 0,
        ids_hash: 0,
        stable_dt: s.stable_dt,
        pid: std::process::id(),
    };
    let (mut p, plan) = match Participant::open(run_id, hello, Duration::from_secs(60)) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("{WHO}: {e}");
            write_summary(out, &json!({ "status": format!("failed: {e}") }));
            return ExitCode::from(1);
        }
    };
    let n = plan.interface_count as usize;
    let names: Vec<String> = ["mean_disp_x", "mean_disp_y", "mean_disp_z"][..s.dim]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let dt = plan.time_window;
    let mut state = Vec::new();
    let mut x0: Vec<f32> = Vec::new();
    let mut forces = vec![0.0f32; 3 * n];
    // Its state: the initial interface positions (the spring's rest) and the last forces (which
    // parallel-explicit re-sends at the restart's boundary).
    let restored = read_checkpoint(restart, "fluid", plan.first_window).and_then(|v| {
        let Some(v) = v else { return Ok(()) };
        let field = |k: &str| -> Result<Vec<f32>, String> {
            let a: Vec<f32> =
                serde_json::from_value(v[k].clone()).map_err(|e| format!("`{k}`: {e}"))?;
            if a.len() == 3 * n {
                Ok(a)
            } else {
                Err(format!("`{k}` has {} values, not {}", a.len(), 3 * n))
            }
        };
        x0 = field("x0")?;
        forces = field("forces")?;
        Ok(())
    });
    if let Err(e) = restored {
        eprintln!("{WHO}: cannot restart: {e}");
        p.report_error(&format!("cannot restart: {e}"));
        write_summary(
            out,
            &json!({ "status": format!("failed: cannot restart: {e}") }),
        );
        return ExitCode::from(1);
    }
    let w0 = plan.first_window;
    let t_restart = restart.map(|_| w0 as f64 * dt);
    let mut probes: Option<ProbeCsv> = probe_file(&out.join("probes.csv"), &names, t_restart)
        .map_err(|e| eprintln!("{WHO}: probes.csv: {e}"))
        .ok();
    let mut windows = 0u64;
    let parallel = plan.scheme == Scheme::ParallelExplicit;
    let implicit = plan.scheme.is_implicit();
    let result = (|| -> Result<&'static str, InterfaceError> {
        // The solid's geometry (volumes): a spring force needs none, but the protocol sends it first.
        let mut volumes = Vec::new();
        p.read_volumes(&mut volumes)?;
        if parallel {
            // Forces of the initial state (no displacement yet), or of the restored one.
            p.write(w0, &forces)?;
        }
        if implicit {
            // the state at the first window (the coupler's relay of the solid's)
            p.read(w0, &mut state)?;
            if w0 == 0 {
                x0 = (0..n)
                    .flat_map(|i| state[9 * i..9 * i + 3].to_vec())
                    .collect();
            }
        }
        windows = w0;
        for w in w0..plan.windows {
            if terminated(&term) {
                return Ok("interrupted: SIGTERM");
            }
            Fault::at_window_start(fault, w, WHO);
            loop {
                match p.begin_window(w)? {
                    Command::Go => break,
                    Command::Stop { reason } => {
                        eprintln!("{WHO}: stopped by the coupler: {reason}");
                        return Ok("stopped by the coupler");
                    }
                    Command::Save { window } => {
                        let st = json!({ "x0": x0, "forces": forces });
                        write_checkpoint(out, "fluid", window, st)
                            .map_err(|e| InterfaceError::Protocol(format!("checkpoint: {e}")))?;
                        p.saved(window)?;
                    }
                }
            }
            if implicit && w > w0 {
                // the start state of the window (the accepted previous one), relayed
                p.read(w, &mut state)?;
            }
            let mut mean = vec![0.0f64; s.dim];
            // Implicit schemes: each iteration reads the coupler's guess of the state at the
            // window's end; the spring force depends on the positions only, so nothing to restore.
            p.iterate_window(w, &mut Stateless, |p, _, _| -> Result<(), InterfaceError> {
                p.read(if implicit { w + 1 } else { w }, &mut state)?;
                if w == 0 && !implicit {
                    x0 = (0..n)
                        .flat_map(|i| state[9 * i..9 * i + 3].to_vec())
                        .collect();
                }
                mean.iter_mut().for_each(|m| *m = 0.0);
                for i in 0..n {
                    for d in 0..3 {
                        let u = state[9 * i + d] - x0[3 * i + d];
                        forces[3 * i + d] = (-s.stiffness * f64::from(u)) as f32;
                        if d < s.dim {
                            mean[d] += f64::from(u) / n as f64;
                        }
                    }
                }
                if Fault::nan_now(fault, w) {
                    forces[0] = f32::NAN;
                }
                p.write(if parallel { w + 1 } else { w }, &forces)
            })?;
            if let Some(pr) = probes.as_mut() {
                if w == 0 {
                    // implicit: the row at t = 0 is the initial state (no displacement)
                    let first = if implicit {
                        vec![0.0; s.dim]
                    } else {
                        mean.clone()
                    };
                    let _ = pr.row(0.0, &first);
                }
                if probe_due(w, plan.probe_every) {
                    let _ = pr.row((w + 1) as f64 * dt, &mean);
                }
            }
            // The checkpoint of boundary w + 1, before WindowDone(w) (the coupler's follows it).
            if plan.checkpoint_every > 0 && (w + 1) % plan.checkpoint_every == 0 {
                let st = json!({ "x0": x0, "forces": forces });
                if let Err(e) = write_checkpoint(out, "fluid", w + 1, st) {
                    eprintln!(
                        "{WHO}: cannot write the checkpoint of window {}: {e}",
                        w + 1
                    );
                }
            }
            p.end_window(w, s.stable_dt)?;
            windows = w + 1;
        }
        Ok("completed")
    })();
    finish(p, out, WHO, result, &term, |status, timings| {
        json!({
            "status": status,
            "participant": WHO,
            "interface_particles": n,
            "windows": windows,
            "wall_time_s": started.elapsed().as_secs_f64(),
            "timings": timings,
        })
    })
}

/// The fake fluid's window changes nothing an iteration must restore (the force is a function of the
/// state read).
struct Stateless;

impl WindowState for Stateless {
    type Snapshot = ();
    fn save_window(&mut self) {}
    fn restore_window(&mut self, _: &()) {}
}
