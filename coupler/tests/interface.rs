//! The interface library between processes: this test binary plays the coupler (a `Hub`) and re-spawns
//! itself as the fluid and the solid participants (`child` below, selected by environment variables).

use std::process::{Child, Command as Proc, Stdio};
use std::time::{Duration, Instant};

use coupler::{
    check_hellos, ids_hash, leftover_services, new_run_id, Command, Hello, Hub, InterfaceError,
    Participant, Plan, Role, Scheme, StatusMessage,
};

const N: u32 = 4;

fn hello(role: Role, dimension: u32, count: u32) -> Hello {
    Hello {
        role,
        dimension,
        interface_count: count,
        ids_hash: ids_hash(0..count),
        stable_dt: 1e-3,
        pid: std::process::id(),
    }
}

/// The participant side; does nothing unless started by `spawn`.
#[test]
fn child() {
    let Ok(mode) = std::env::var("IFACE_MODE") else {
        return;
    };
    let role = match std::env::var("IFACE_ROLE").unwrap().as_str() {
        "fluid" => Role::Fluid,
        _ => Role::Solid,
    };
    let run_id = std::env::var("IFACE_RUN").unwrap();
    let code = match run_child(&mode, role, &run_id) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("child {role} ({mode}): {e}");
            1
        }
    };
    std::process::exit(code);
}

fn run_child(mode: &str, role: Role, run_id: &str) -> Result<(), String> {
    let timeout = Duration::from_secs(10);
    let count = if role == Role::Solid { N } else { 0 };
    match mode {
        "version" => {
            let r = Participant::open_with_version(run_id, hello(role, 2, count), 99, timeout);
            match r {
                Err(InterfaceError::Refused { reason }) if reason.contains("version 99") => Ok(()),
                Err(e) => Err(format!("expected a refusal naming version 99, got {e}")),
                Ok(_) => Err("expected a refusal, got a plan".into()),
            }
        }
        "dimension" | "count" => {
            let (dim, count) = match (mode, role) {
                ("dimension", Role::Solid) => (3, count),
                ("count", Role::Fluid) => (2, N + 1),
                _ => (2, count),
            };
            match Participant::open(run_id, hello(role, dim, count), timeout) {
                Err(InterfaceError::Refused { reason }) if reason.contains(mode) => Ok(()),
                Err(e) => Err(format!("expected a refusal naming {mode}, got {e}")),
                Ok(_) => Err("expected a refusal, got a plan".into()),
            }
        }
        "roundtrip" | "nan" => {
            let (mut p, plan) = Participant::open(run_id, hello(role, 2, count), timeout)
                .map_err(|e| e.to_string())?;
            let nan = mode == "nan";
            let r = exchange(&mut p, &plan, role, nan);
            match (r, nan, role) {
                (Err(InterfaceError::NonFinite { peer, tag, index }), true, Role::Fluid) => {
                    if peer == Role::Solid && tag == 0 && index == 5 {
                        p.report_error("NaN seen as expected");
                        Ok(())
                    } else {
                        Err(format!("wrong NonFinite: {peer} {tag} {index}"))
                    }
                }
                (Err(InterfaceError::Stopped { .. }), true, Role::Solid) => Ok(()),
                (Err(e), _, _) => {
                    p.report_error(&e.to_string());
                    Err(e.to_string())
                }
                (Ok(()), false, _) => p.finalize().map_err(|e| e.to_string()),
                (Ok(()), true, _) => Err("the NaN went unnoticed".into()),
            }
        }
        m => Err(format!("unknown mode {m}")),
    }
}

/// The data-tag contract (serial-explicit): the solid writes state 0, then per window reads forces n
/// and writes state n + 1; the fluid reads state n and writes forces n. Values encode the tag so a
/// mix-up shows.
fn exchange(p: &mut Participant, plan: &Plan, role: Role, nan: bool) -> Result<(), InterfaceError> {
    let n_part = plan.interface_count as usize;
    let mut buf = Vec::new();
    match role {
        Role::Solid => {
            let mut state = vec![0.0f32; 9 * n_part];
            if nan {
                state[5] = f32::NAN;
            }
            p.write(0, &state)?;
            for n in 0..plan.windows {
                if let Command::Stop { reason } = p.begin_window(n)? {
                    return Err(InterfaceError::Stopped { reason });
                }
                p.read(n, &mut buf)?;
                assert!(
                    buf.iter().all(|&v| v == -(n as f32)),
                    "forces of window {n}"
                );
                state.fill((n + 1) as f32);
                p.write(n + 1, &state)?;
                p.end_window(n, 1.0)?;
            }
        }
        Role::Fluid => {
            for n in 0..plan.windows {
                if let Command::Stop { reason } = p.begin_window(n)? {
                    return Err(InterfaceError::Stopped { reason });
                }
                p.read(n, &mut buf)?;
                assert_eq!(buf.len(), 9 * n_part);
                assert!(buf.iter().all(|&v| v == n as f32), "state of window {n}");
                p.write(n, &vec![-(n as f32); 3 * n_part])?;
                p.end_window(n, 1e-3)?;
            }
        }
    }
    assert!(!p.is_coupling_ongoing());
    Ok(())
}

fn spawn(mode: &str, role: Role, run_id: &str) -> Child {
    // the test `child` of this module, by its name in the integration binary (`tests/main.rs`)
    Proc::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "interface::child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("IFACE_MODE", mode)
        .env("IFACE_ROLE", role.as_str())
        .env("IFACE_RUN", run_id)
        .stdout(Stdio::null())
        .spawn()
        .unwrap()
}

fn plan(windows: u64) -> Plan {
    Plan {
        scheme: Scheme::SerialExplicit,
        time_window: 1e-3,
        substeps: 1,
        windows,
        probe_every: 1,
        output_every: 1,
        interface_count: N,
        ids_hash: ids_hash(0..N),
        timeout_s: 10.0,
        first_window: 0,
        checkpoint_every: 0,
    }
}

/// Runs the hub side of one test; returns the statuses it saw and the children's exit codes.
fn drive(mode: &str, windows: u64) -> (Vec<StatusMessage>, [i32; 2], Duration, String) {
    let run_id = new_run_id();
    let mut hub = Hub::create(&run_id).unwrap();
    let mut kids = [
        spawn(mode, Role::Fluid, &run_id),
        spawn(mode, Role::Solid, &run_id),
    ];
    let hellos = hub.wait_hellos(Duration::from_secs(10), || Ok(())).unwrap();
    assert_eq!(hellos.fluid.hello.role, Role::Fluid);
    let mut seen = Vec::new();
    let mut elapsed = Duration::ZERO;
    match check_hellos(&hellos) {
        Err(reason) => hub.refuse(&reason).unwrap(),
        Ok(()) => {
            let t0 = Instant::now();
            hub.send_plan(&plan(windows)).unwrap();
            // Grant like the coupler does: at most two windows ahead of the slower participant.
            hub.grant(1.min(windows - 1)).unwrap();
            let mut done = [0u64; 2];
            let mut finished = 0;
            let deadline = Instant::now() + Duration::from_secs(10);
            while finished < 2 && Instant::now() < deadline {
                if kids.iter_mut().all(|k| k.try_wait().unwrap().is_some()) {
                    seen.extend(hub.poll(Duration::ZERO).unwrap());
                    break;
                }
                for m in hub.poll(Duration::from_millis(50)).unwrap() {
                    match &m {
                        StatusMessage::Finished { .. } => finished += 1,
                        StatusMessage::WindowDone { role, window, .. } => {
                            done[(*role == Role::Solid) as usize] = window + 1;
                            let next = (done[0].min(done[1]) + 1).min(windows - 1);
                            hub.grant(next).unwrap();
                        }
                        StatusMessage::Error { .. } => {
                            hub.stop("a participant failed").unwrap();
                            finished += 1;
                        }
                        _ => {}
                    }
                    seen.push(m);
                }
            }
            elapsed = t0.elapsed();
        }
    }
    let codes = kids
        .each_mut()
        .map(|k| k.wait().unwrap().code().unwrap_or(-1));
    hub.cleanup_dead_nodes();
    drop(hub);
    (seen, codes, elapsed, run_id)
}

#[test]
fn round_trip_carries_windows_and_leaves_nothing() {
    let windows = 200;
    let (seen, codes, elapsed, run_id) = drive("roundtrip", windows);
    assert_eq!(codes, [0, 0]);
    let done = |r: Role| {
        seen.iter()
            .filter(|m| matches!(m, StatusMessage::WindowDone { role, .. } if *role == r))
            .count() as u64
    };
    assert_eq!(done(Role::Fluid), windows);
    assert_eq!(done(Role::Solid), windows);
    let finished: Vec<_> = seen
        .iter()
        .filter_map(|m| match m {
            StatusMessage::Finished { timings, .. } => Some(timings.windows),
            _ => None,
        })
        .collect();
    assert_eq!(finished, vec![windows, windows]);
    eprintln!(
        "{windows} serial windows (two exchanges each) in {:.1} ms: {:.1} us per window",
        elapsed.as_secs_f64() * 1e3,
        elapsed.as_secs_f64() * 1e6 / windows as f64
    );
    assert_eq!(leftover_services(&run_id), Vec::<String>::new());
}

#[test]
fn nan_is_reported_as_non_finite() {
    let (seen, codes, _, run_id) = drive("nan", 3);
    assert_eq!(codes, [0, 0], "{seen:?}");
    assert!(seen.iter().any(|m| matches!(m,
        StatusMessage::Error { role: Role::Fluid, message } if message.contains("NaN seen"))));
    assert_eq!(leftover_services(&run_id), Vec::<String>::new());
}

#[test]
fn wrong_version_is_refused() {
    let (_, codes, _, run_id) = drive("version", 3);
    assert_eq!(codes, [0, 0]);
    assert_eq!(leftover_services(&run_id), Vec::<String>::new());
}

#[test]
fn wrong_dimension_is_refused() {
    let (_, codes, _, run_id) = drive("dimension", 3);
    assert_eq!(codes, [0, 0]);
    assert_eq!(leftover_services(&run_id), Vec::<String>::new());
}

#[test]
fn wrong_count_is_refused() {
    let (_, codes, _, run_id) = drive("count", 3);
    assert_eq!(codes, [0, 0]);
    assert_eq!(leftover_services(&run_id), Vec::<String>::new());
}

#[test]
fn timeout_when_no_participant_comes() {
    let run_id = new_run_id();
    let mut hub = Hub::create(&run_id).unwrap();
    let t0 = Instant::now();
    let mut calls = 0;
    let r = hub.wait_hellos(Duration::from_millis(200), || {
        calls += 1;
        Ok(())
    });
    assert!(matches!(r, Err(InterfaceError::Timeout { .. })), "{r:?}");
    assert!(t0.elapsed() < Duration::from_secs(2));
    assert!(calls > 3, "liveness called {calls} times");
    drop(hub);
    assert_eq!(leftover_services(&run_id), Vec::<String>::new());
}

#[test]
fn ports_may_cross_threads() {
    fn send<T: Send>() {}
    send::<Participant>();
    send::<Hub>();
}
