//! `coupler check` and `coupler run`: validate, spawn, handshake, drive the windows, end cleanly.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use coupler::{
    check_hellos, new_run_id, Hellos, Hub, InterfaceError, Plan, Role, Scheme, StatusMessage,
};

use super::case::{self, Resolved};
use super::checkpoint::{self, Restart};
use super::faults::{shutdown, At, Fault};
use super::implicit::Implicit;
use super::outputs::{merge_probes, write_case, write_summary, Summary};
use super::spawn::{self, describe, Program, Running};

/// What `run` and `check` take from the command line.
pub struct Options {
    /// The case file.
    pub case: PathBuf,
    /// `--set` overrides (with `--end-time` turned into one).
    pub overrides: Vec<String>,
    /// `--fluid-exe`.
    pub fluid_exe: Option<PathBuf>,
    /// `--solid-exe`.
    pub solid_exe: Option<PathBuf>,
    /// `--out` (run only).
    pub out: Option<PathBuf>,
    /// `--restart` (run only).
    pub restart: Option<RestartFrom>,
}

/// `--restart latest|DIR`.
#[derive(Clone, Debug)]
pub enum RestartFrom {
    /// The run's own output folder (`--out`, default `results/<name>`).
    Latest,
    /// An output folder; also the output folder unless `--out` is given.
    Dir(PathBuf),
}

impl RestartFrom {
    /// `latest` or a folder.
    pub fn parse(s: &str) -> RestartFrom {
        if s == "latest" {
            RestartFrom::Latest
        } else {
            RestartFrom::Dir(PathBuf::from(s))
        }
    }
}

/// Exit code for a case that does not pass its checks.
pub const EXIT_CASE: u8 = 2;

/// Checks the header and `[coupling]`, then both participants' parts (both are run, so every error
/// shows). Prints the errors; `Err` carries the exit code.
pub fn validate(o: &Options) -> Result<(Resolved, [Program; 2]), u8> {
    let case = match case::load(&o.case, &o.overrides) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            return Err(EXIT_CASE);
        }
    };
    let progs = [
        spawn::program(Role::Fluid, o.fluid_exe.as_deref(), &case),
        spawn::program(Role::Solid, o.solid_exe.as_deref(), &case),
    ];
    // A table our own solver needs, missing: one error with a hint, before any participant's check
    // (which would report the table and then every key it should hold).
    let missing: Vec<spillway_infra::case::Diagnostic> = progs
        .iter()
        .zip(["fluid", "solid"])
        .zip(case.tables)
        .filter(|((p, table), present)| {
            let ours = format!("{table}-solver");
            !present && p.exe.file_stem().is_some_and(|s| s == ours.as_str())
        })
        .map(|((_, table), _)| {
            let alone = if table == "fluid" { "solid" } else { "fluid" };
            spillway_infra::case::Diagnostic::at_file(
                table.to_string(),
                format!(
                    "missing table `[{table}]`: a coupled case needs `[fluid]` and `[solid]` (and \
                     usually `[coupling]`); a case with the {alone} alone runs with \
                     `{alone}-solver run CASE`"
                ),
            )
        })
        .collect();
    if !missing.is_empty() {
        let e = spillway_infra::case::CaseError {
            file: o.case.clone(),
            diagnostics: missing,
        };
        eprint!("{e}");
        return Err(EXIT_CASE);
    }
    let mut failed = false;
    for p in &progs {
        if let Err(e) = spawn::find_launcher(p) {
            eprintln!("{}: {e}", o.case.display());
            failed = true;
        }
    }
    for p in &progs {
        if let Err(e) = spawn::check(p, &case, Duration::from_secs_f64(case.timeout)) {
            eprintln!("coupler: the {} rejects the case: {e}", p.role);
            failed = true;
        }
    }
    if failed {
        return Err(EXIT_CASE);
    }
    Ok((case, progs))
}

/// `coupler check`.
pub fn check(o: &Options) -> u8 {
    match validate(o) {
        Ok((case, progs)) => {
            eprintln!(
                "coupler: case `{}` is valid ({}D, end time {} s, scheme {}, fluid `{}`, solid `{}`)",
                case.name,
                case.dimension,
                case.end_time,
                case.scheme.as_str(),
                progs[0].exe.display(),
                progs[1].exe.display()
            );
            if let [Some(f), Some(s)] = case.spacings {
                eprintln!(
                    "coupler: spacings: fluid.dx = {f} m, solid.dx = {s} m, ratio fluid/solid {:.3}{}",
                    f / s,
                    if s > f * (1.0 + 1e-9) {
                        " (the fluid refuses a solid coarser than itself at the handshake)"
                    } else {
                        ""
                    }
                );
            }
            0
        }
        Err(code) => code,
    }
}

/// The plan from the case and the hellos (see `docs/interface.md`).
pub fn make_plan(case: &Resolved, h: &Hellos) -> Plan {
    let requested = case.time_window.unwrap_or(h.fluid.hello.stable_dt);
    let n_p = (case.probe_interval / requested - 1e-9).ceil().max(1.0);
    let dt_w = case.probe_interval / n_p;
    let probe_every = n_p as u64;
    let output_every = probe_every * (case.output_interval / case.probe_interval).round() as u64;
    let windows = (case.end_time / dt_w - 1e-9).ceil().max(1.0) as u64;
    let substeps = case
        .substeps
        .unwrap_or_else(|| (dt_w / h.solid.hello.stable_dt - 1e-9).ceil().max(1.0) as u32);
    Plan {
        scheme: case.scheme,
        time_window: dt_w,
        substeps,
        windows,
        probe_every,
        output_every,
        interface_count: h.solid.hello.interface_count,
        ids_hash: h.solid.hello.ids_hash,
        // Participants wait twice the coupler's silence limit, so that the coupler, which sees both,
        // names a silent participant before its waiting peer times out.
        timeout_s: 2.0 * case.timeout,
        first_window: 0,
        checkpoint_every: checkpoint::every(case.checkpoint_interval, dt_w),
    }
}

struct Signals {
    int: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

impl Signals {
    fn install() -> Signals {
        let s = Signals {
            int: Arc::new(AtomicBool::new(false)),
            term: Arc::new(AtomicBool::new(false)),
        };
        let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, s.int.clone());
        let _ = signal_hook::flag::register(signal_hook::consts::SIGTERM, s.term.clone());
        s
    }

    fn which(&self) -> Option<&'static str> {
        if self.int.load(Ordering::Relaxed) {
            Some("SIGINT")
        } else if self.term.load(Ordering::Relaxed) {
            Some("SIGTERM")
        } else {
            None
        }
    }
}

fn idx(r: Role) -> usize {
    match r {
        Role::Fluid => 0,
        Role::Solid => 1,
    }
}

/// The state of a run in progress.
struct Drive {
    plan: Plan,
    /// `coupling.timeout`, s.
    silence_s: f64,
    done: [u64; 2],
    finished: [bool; 2],
    heard: [Instant; 2],
    granted: u64,
    /// The highest window boundary considered for a coupler checkpoint.
    boundary: u64,
    next_progress: u64,
    started: Instant,
    /// When the first grant went out.
    loop_started: Instant,
    /// From the first grant to the last window's WindowDone from both participants, s: the window loop
    /// without start-up (spawn, handshake) or finalize.
    loop_s: Option<f64>,
    /// The boundary each participant last reported saved (clean shutdown).
    saved: [Option<u64>; 2],
}

impl Drive {
    fn at(&self, r: Role) -> At {
        let w = self.done[idx(r)];
        At {
            window: w,
            t: w as f64 * self.plan.time_window,
        }
    }

    fn slowest(&self) -> At {
        let w = self.done[0].min(self.done[1]);
        At {
            window: w,
            t: w as f64 * self.plan.time_window,
        }
    }
}

/// `coupler run`: returns the exit code.
pub fn run(o: &Options) -> u8 {
    let signals = Signals::install();
    let (case, progs) = match validate(o) {
        Ok(v) => v,
        Err(code) => return code,
    };
    let out = match (&o.out, &o.restart) {
        (Some(out), _) => out.clone(),
        (None, Some(RestartFrom::Dir(d))) => d.clone(),
        (None, _) => Path::new("results").join(&case.name),
    };
    let out = std::path::absolute(&out).unwrap_or(out);
    // A restart is checked before anything is spawned or written.
    let restart = match &o.restart {
        None => None,
        Some(from) => {
            let dir = match from {
                RestartFrom::Latest => out.clone(),
                RestartFrom::Dir(d) => std::path::absolute(d).unwrap_or_else(|_| d.clone()),
            };
            match checkpoint::find(&dir, &case) {
                Ok(r) => {
                    eprintln!(
                        "coupler: restarting from window {} (t = {} s) of run {}: {}; fluid {}, solid {}",
                        r.window,
                        r.time,
                        r.run_id,
                        r.checkpoint.display(),
                        r.participants[0].display(),
                        r.participants[1].display()
                    );
                    Some(r)
                }
                Err(e) => {
                    eprintln!("coupler: {e}");
                    return EXIT_CASE;
                }
            }
        }
    };
    for d in [out.clone(), out.join("fluid"), out.join("solid")] {
        if let Err(e) = std::fs::create_dir_all(&d) {
            eprintln!("coupler: cannot create {}: {e}", d.display());
            return 1;
        }
    }
    let run_id = new_run_id();
    eprintln!(
        "coupler: run id {run_id}, case `{}`, output {}",
        case.name,
        out.display()
    );
    if let Err(e) = write_case(&out, &case, None) {
        eprintln!("coupler: cannot write case.toml: {e}");
        return 1;
    }
    let started = Instant::now();
    let mut running: Vec<Running> = Vec::new();
    let mut plan: Option<Plan> = None;
    let mut done_windows = restart.as_ref().map_or(0, |r| r.window);
    let mut window_loop_s = None;
    let mut iterations = None;

    let mut hub = None;
    let result = match Hub::create(&run_id) {
        Err(e) => Err(Fault::Handshake(format!(
            "cannot create the run's services: {e}"
        ))),
        Ok(h) => session(
            hub.insert(h),
            &Session {
                case: &case,
                progs: &progs,
                out: &out,
                run_id: &run_id,
                signals: &signals,
                started: &started,
                restart: restart.as_ref(),
            },
            &mut running,
            &mut plan,
            &mut done_windows,
            &mut window_loop_s,
            &mut iterations,
        ),
    };
    let (status, code) = match result {
        // Both finished and exited 0: nothing left to stop.
        Ok(()) => ("completed".to_string(), 0),
        Err(fault) => {
            let msg = fault.to_string();
            eprintln!("coupler: {msg}");
            shutdown(hub.take(), &msg, &mut running);
            (fault.status(), fault.exit_code())
        }
    };
    // Reap anything still there (a clean run has none), then let the services go.
    spawn::terminate(&mut running, super::faults::KILL_GRACE);
    // The pid files name processes that are gone now, however the run ended.
    for role in ["fluid", "solid"] {
        let _ = std::fs::remove_file(out.join(format!("{role}.pid")));
    }
    if let Some(h) = hub.take() {
        h.cleanup_dead_nodes();
    }
    // A participant killed a moment ago may not be seen as dead at once: look again, briefly.
    for _ in 0..20 {
        if coupler::leftover_services(&run_id).is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let probes = merge_probes(&out).unwrap_or_else(|e| {
        eprintln!("coupler: cannot merge probes.csv: {e}");
        None
    });
    let mut exit_codes = [None, None];
    let mut pids = [None, None];
    let mut endings = ["not started".to_string(), "not started".to_string()];
    for r in &running {
        pids[idx(r.role)] = Some(r.child.id());
        if let Some(s) = r.status {
            exit_codes[idx(r.role)] = s.code();
            endings[idx(r.role)] = describe(s);
        }
    }
    let summary = Summary {
        case: &case,
        run_id: &run_id,
        status: status.clone(),
        plan: plan.as_ref(),
        windows_done: done_windows,
        wall_s: started.elapsed().as_secs_f64(),
        window_loop_s,
        exit_codes,
        pids,
        endings,
        probes,
        iterations,
        restarted_from: restart.as_ref().map(|r| {
            serde_json::json!({
                "window": r.window,
                "time": r.time,
                "checkpoint": r.checkpoint.display().to_string(),
                "run_id": r.run_id,
            })
        }),
    };
    if let Err(e) = write_summary(&out, &summary) {
        eprintln!("coupler: cannot write summary.json: {e}");
    }
    eprintln!(
        "coupler: {status}; {done_windows} windows in {:.2} s wall; outputs in {}",
        started.elapsed().as_secs_f64(),
        out.display()
    );
    code
}

/// What a session needs from `run`.
struct Session<'a> {
    case: &'a Resolved,
    progs: &'a [Program; 2],
    out: &'a Path,
    run_id: &'a str,
    signals: &'a Signals,
    started: &'a Instant,
    restart: Option<&'a Restart>,
}

/// Starts the participants, does the handshake and drives the windows.
fn session(
    hub: &mut Hub,
    ctx: &Session<'_>,
    running: &mut Vec<Running>,
    plan: &mut Option<Plan>,
    done_windows: &mut u64,
    window_loop_s: &mut Option<f64>,
    iterations: &mut Option<serde_json::Value>,
) -> Result<(), Fault> {
    let Session {
        case,
        progs,
        out,
        run_id,
        signals,
        started,
        restart,
    } = *ctx;
    if case.scheme.is_implicit() {
        // before any participant starts: the coupler reads every sample
        hub.open_relay()
            .map_err(|e| Fault::Handshake(format!("cannot open the relay: {e}")))?;
    }
    for p in progs {
        let dir = out.join(p.role.as_str());
        let from = restart.map(|r| r.participants[idx(p.role)].as_path());
        match spawn::start(p, case, run_id, &dir, from) {
            Ok(child) => {
                eprintln!(
                    "coupler: started the {} (pid {}): {} participant ...",
                    p.role,
                    child.id(),
                    p.describe()
                );
                // OUT/<role>.pid: which process to watch (or stop) while the run goes on
                let _ = std::fs::write(
                    out.join(format!("{}.pid", p.role.as_str())),
                    format!("{}\n", child.id()),
                );
                running.push(Running {
                    role: p.role,
                    child,
                    status: None,
                });
            }
            Err(m) => return Err(Fault::Handshake(m)),
        }
    }
    // Handshake.
    let timeout = Duration::from_secs_f64(case.timeout);
    let mut exited: Option<(Role, String)> = None;
    let hellos = hub.wait_hellos(timeout, || {
        if let Some(signal) = signals.which() {
            return Err(InterfaceError::Stopped {
                reason: signal.to_string(),
            });
        }
        for r in running.iter_mut() {
            if let Some(s) = r.poll() {
                exited = Some((r.role, describe(s)));
                return Err(InterfaceError::CouplerGone);
            }
        }
        Ok(())
    });
    let hellos = match hellos {
        Ok(h) => h,
        Err(e) => {
            let f = match (e, exited) {
                (_, Some((role, how))) => Fault::Exited {
                    role,
                    how,
                    at: None,
                },
                (InterfaceError::Stopped { reason }, None) => Fault::Interrupted {
                    signal: if reason == "SIGINT" {
                        "SIGINT"
                    } else {
                        "SIGTERM"
                    },
                    at: None,
                },
                (InterfaceError::PeerError { role, message }, None) => Fault::Reported {
                    role,
                    message,
                    at: None,
                },
                (e, None) => Fault::Handshake(format!("handshake failed: {e}")),
            };
            return Err(f);
        }
    };
    if let Err(reason) = check_hellos(&hellos) {
        let _ = hub.refuse(&reason);
        return Err(Fault::Handshake(format!(
            "the participants were refused: {reason}"
        )));
    }
    let mut p = make_plan(case, &hellos);
    if let Some(r) = restart {
        p.first_window = r.window;
        let mut diffs = Vec::new();
        if p.scheme.as_str() != r.scheme {
            diffs.push(format!(
                "scheme {} (checkpoint: {})",
                p.scheme.as_str(),
                r.scheme
            ));
        }
        if p.time_window != r.time_window {
            diffs.push(format!(
                "time_window {:e} s (checkpoint: {:e} s)",
                p.time_window, r.time_window
            ));
        }
        if p.substeps != r.substeps {
            diffs.push(format!(
                "substeps {} (checkpoint: {})",
                p.substeps, r.substeps
            ));
        }
        if !diffs.is_empty() {
            let reason = format!(
                "cannot restart from {}: the plan differs from the checkpointed one: {}",
                r.checkpoint.display(),
                diffs.join(", ")
            );
            let _ = hub.refuse(&reason);
            return Err(Fault::Restart(reason));
        }
        if p.first_window >= p.windows {
            let reason = format!(
                "cannot restart from {}: window {} is not before the last window {}: nothing to continue, raise --end-time",
                r.checkpoint.display(),
                r.window,
                p.windows
            );
            let _ = hub.refuse(&reason);
            return Err(Fault::Restart(reason));
        }
    }
    eprintln!(
        "coupler: plan: {} windows of {:e} s ({} scheme, solid substeps {}, probes every {} windows, outputs every {}), {} interface particles; fluid suggests {:e} s, solid stable {:e} s",
        p.windows,
        p.time_window,
        p.scheme.as_str(),
        p.substeps,
        p.probe_every,
        p.output_every,
        p.interface_count,
        hellos.fluid.hello.stable_dt,
        hellos.solid.hello.stable_dt
    );
    if p.checkpoint_every > 0 {
        eprintln!(
            "coupler: checkpoints every {} windows ({:e} s; checkpoint_interval {} s), newest {} kept",
            p.checkpoint_every,
            p.checkpoint_every as f64 * p.time_window,
            case.checkpoint_interval.unwrap_or_default(),
            checkpoint::KEEP
        );
    }
    if p.first_window > 0 {
        eprintln!(
            "coupler: continuing at window {} (t = {} s)",
            p.first_window,
            p.first_window as f64 * p.time_window
        );
    }
    let _ = write_case(out, case, Some((&p, run_id)));
    *plan = Some(p.clone());
    let mut imp = match case.implicit {
        Some(settings) => {
            hub.open_relay_writers(p.interface_count)
                .map_err(|e| Fault::Handshake(format!("cannot open the relay: {e}")))?;
            let restored = restart.map(|r| r.scheme_state.clone());
            if restored.as_ref().is_some_and(|v| v.is_null()) {
                let reason = format!(
                    "cannot restart from {}: it holds no implicit scheme state (scheme_state is null)",
                    restart.map_or(String::new(), |r| r.checkpoint.display().to_string())
                );
                let _ = hub.refuse(&reason);
                return Err(Fault::Restart(reason));
            }
            eprintln!(
                "coupler: implicit: convergence {:e}, at most {} iterations per window, acceleration {:?}",
                settings.convergence, settings.max_iterations, settings.method
            );
            Some(Implicit::new(p.scheme, settings, &p, restored))
        }
        None => None,
    };
    if let Err(e) = hub.send_plan(&p) {
        return Err(Fault::Handshake(format!("cannot send the plan: {e}")));
    }
    let w0 = p.first_window;
    let mut d = Drive {
        plan: p,
        silence_s: case.timeout,
        done: [w0, w0],
        finished: [false, false],
        heard: [Instant::now(); 2],
        granted: w0,
        boundary: w0,
        next_progress: 1,
        started: *started,
        loop_started: Instant::now(),
        loop_s: None,
        saved: [None, None],
    };
    // Progress lines continue from where the restart is.
    while d.next_progress <= 20 && w0 * 20 >= d.next_progress * d.plan.windows {
        d.next_progress += 1;
    }
    // implicit: one window at a time, the next granted once this one converged
    let first = if imp.is_some() {
        w0
    } else {
        (w0 + 1).min(d.plan.windows - 1)
    };
    d.loop_started = Instant::now();
    if let Err(e) = hub.grant(first) {
        return Err(Fault::Handshake(format!("cannot grant: {e}")));
    }
    d.granted = first;
    let mut on_boundary = |plan: &Plan, b: u64, state: serde_json::Value| match checkpoint::write(
        out,
        case,
        plan,
        run_id,
        b,
        started.elapsed().as_secs_f64(),
        state,
    ) {
        Ok(path) => eprintln!(
            "coupler: checkpoint of window {b} (t = {:.6} s): {}",
            b as f64 * plan.time_window,
            path.display()
        ),
        Err(e) => eprintln!("coupler: cannot write the checkpoint of window {b}: {e}"),
    };
    let r = drive(hub, &mut d, &mut imp, running, signals, &mut on_boundary);
    *done_windows = d.done[0].min(d.done[1]);
    *window_loop_s = d.loop_s;
    *iterations = imp.as_ref().map(Implicit::summary);
    r
}

/// One pass of the implicit scheme's relay: what came in, acted on; silence clocks restarted for who
/// sent data.
fn pump(hub: &Hub, d: &mut Drive, imp: &mut Option<Implicit>) -> Result<bool, Fault> {
    let Some(i) = imp.as_mut() else {
        return Ok(false);
    };
    let p = i.pump(hub).map_err(Fault::Coupling)?;
    for (k, h) in p.heard.iter().enumerate() {
        if *h {
            d.heard[k] = Instant::now();
        }
    }
    Ok(p.heard.iter().any(|h| *h))
}

fn scheme_state(imp: &Option<Implicit>, b: u64) -> serde_json::Value {
    imp.as_ref()
        .map_or(serde_json::Value::Null, |i| i.state_at(b))
}

/// The window loop: grants ahead, collects statuses, watches the children and the clock.
fn drive(
    hub: &mut Hub,
    d: &mut Drive,
    imp: &mut Option<Implicit>,
    running: &mut [Running],
    signals: &Signals,
    on_boundary: &mut dyn FnMut(&Plan, u64, serde_json::Value),
) -> Result<(), Fault> {
    // The silence limit is the case's timeout (the participants' waits get twice that).
    let timeout = Duration::from_secs_f64(d.silence_s);
    let last = d.plan.windows - 1;
    loop {
        if let Some(signal) = signals.which() {
            save_on_shutdown(hub, d, imp, running, on_boundary);
            return Err(Fault::Interrupted {
                signal,
                at: Some(d.slowest()),
            });
        }
        if imp.is_some() {
            // statuses and data alike wake the coupler: take both, sleep only when neither came
            let msgs = hub
                .poll(Duration::ZERO)
                .map_err(|e| Fault::Handshake(format!("receiving statuses: {e}")))?;
            let quiet = msgs.is_empty();
            handle(d, msgs)?;
            if !pump(hub, d, imp)? && quiet {
                hub.wait_wake(Duration::from_millis(20))
                    .map_err(|e| Fault::Handshake(format!("waiting: {e}")))?;
            }
        } else {
            let msgs = hub
                .poll(Duration::from_millis(20))
                .map_err(|e| Fault::Handshake(format!("receiving statuses: {e}")))?;
            handle(d, msgs)?;
        }
        // Coupler checkpoints at the boundaries both participants have passed (each wrote its own
        // checkpoint of the boundary before its WindowDone).
        let slow = d.done[0].min(d.done[1]);
        while d.boundary < slow {
            d.boundary += 1;
            if d.plan.checkpoint_every > 0 && d.boundary % d.plan.checkpoint_every == 0 {
                on_boundary(&d.plan, d.boundary, scheme_state(imp, d.boundary));
            }
        }
        // Grant ahead: up to two windows beyond the slower participant's last completed one;
        // implicit: the window after the last converged one.
        let target = match imp {
            Some(i) => i.accepted.min(last),
            None => (d.done[0].min(d.done[1]) + 1).min(last),
        };
        if target > d.granted {
            hub.grant(target)
                .map_err(|e| Fault::Handshake(format!("cannot grant window {target}: {e}")))?;
            d.granted = target;
        }
        progress(d, imp.as_ref());
        // The children: exits first.
        for r in running.iter_mut() {
            let role = r.role;
            if let Some(s) = r.poll() {
                if !d.finished[idx(role)] {
                    // A Finished or Error sent just before exiting may still be queued.
                    let late = hub.poll(Duration::ZERO).unwrap_or_default();
                    handle(d, late)?;
                }
                if !d.finished[idx(role)] || !s.success() {
                    return Err(Fault::Exited {
                        role,
                        how: describe(s),
                        at: Some(d.at(role)),
                    });
                }
            }
        }
        // Then silence. A participant blocked on a silent peer is silent too, so once anyone has been
        // silent too long, blame the one behind: fewer windows done; on a tie, in serial-explicit the
        // fluid (it goes first), in parallel-explicit the one heard from least recently.
        let overdue = running
            .iter()
            .any(|r| r.status.is_none() && d.heard[idx(r.role)].elapsed() > timeout);
        let serial = matches!(
            d.plan.scheme,
            Scheme::SerialExplicit | Scheme::SerialImplicit
        );
        let silent = running
            .iter()
            .filter(|r| overdue && r.status.is_none())
            .map(|r| r.role)
            .min_by_key(|r| {
                let tie = if serial {
                    idx(*r) as u128
                } else {
                    d.started
                        .elapsed()
                        .as_nanos()
                        .saturating_sub(d.heard[idx(*r)].elapsed().as_nanos())
                };
                (d.done[idx(*r)], tie)
            });
        if let Some(role) = silent {
            return Err(if d.finished[idx(role)] {
                Fault::Exited {
                    role,
                    how: format!("still running {} s after finishing", d.silence_s),
                    at: Some(d.at(role)),
                }
            } else {
                Fault::Silent {
                    role,
                    seconds: d.silence_s,
                    at: d.at(role),
                }
            });
        }
        if running
            .iter_mut()
            .all(|r| r.poll().is_some_and(|s| s.success()))
            && d.finished.iter().all(|f| *f)
        {
            return Ok(());
        }
    }
}

/// A clean shutdown's checkpoint: nothing is granted beyond the last grant `G`; once both participants
/// have done window `G`, both are asked to save boundary `W = G + 1` (Save), and when both have answered
/// Saved the coupler writes its own checkpoint of `W`, so `--restart` continues from the very boundary
/// the run stopped at. Best effort, bounded by the silence limit (at most 30 s): a participant that
/// fails, exits or does not answer leaves the last periodic checkpoint as the restart point.
fn save_on_shutdown(
    hub: &mut Hub,
    d: &mut Drive,
    imp: &mut Option<Implicit>,
    running: &mut [Running],
    on_boundary: &mut dyn FnMut(&Plan, u64, serde_json::Value),
) {
    let w = d.granted + 1;
    if w >= d.plan.windows {
        return;
    }
    let limit = Duration::from_secs_f64(d.silence_s.min(30.0));
    let start = Instant::now();
    let mut asked = false;
    while start.elapsed() < limit {
        if running.iter_mut().any(|r| r.poll().is_some()) {
            break;
        }
        let Ok(msgs) = hub.poll(Duration::from_millis(20)) else {
            break;
        };
        if handle(d, msgs).is_err() {
            break;
        }
        // implicit: the granted window still iterates to its end
        if pump(hub, d, imp).is_err() {
            break;
        }
        if !asked && d.done.iter().all(|&n| n >= w) {
            if hub.save(w).is_err() {
                break;
            }
            asked = true;
        }
        if d.saved.iter().all(|s| *s == Some(w)) {
            eprintln!(
                "coupler: both participants saved window boundary {w} (t = {:.6} s)",
                w as f64 * d.plan.time_window
            );
            on_boundary(&d.plan, w, scheme_state(imp, w));
            return;
        }
    }
    eprintln!(
        "coupler: no checkpoint at the stop (the participants did not both save boundary {w}); the last periodic one remains the restart point"
    );
}

fn handle(d: &mut Drive, msgs: Vec<StatusMessage>) -> Result<(), Fault> {
    for m in msgs {
        let role = m.role();
        d.heard[idx(role)] = Instant::now();
        match m {
            StatusMessage::WindowDone { window, .. } => {
                d.done[idx(role)] = d.done[idx(role)].max(window + 1);
                if d.loop_s.is_none() && d.done.iter().all(|&n| n >= d.plan.windows) {
                    d.loop_s = Some(d.loop_started.elapsed().as_secs_f64());
                }
            }
            StatusMessage::Saved { window, .. } => d.saved[idx(role)] = Some(window),
            StatusMessage::Finished { timings, .. } => {
                d.finished[idx(role)] = true;
                eprintln!(
                    "coupler: the {role} finished: {} windows, {:.3} s waiting, {:.3} s exchanging",
                    timings.windows, timings.wait_s, timings.exchange_s
                );
            }
            StatusMessage::Error { message, .. } => {
                return Err(Fault::Reported {
                    role,
                    message,
                    at: Some(d.at(role)),
                })
            }
            StatusMessage::Hello { .. } => {
                return Err(Fault::Reported {
                    role,
                    message: "sent a second hello during the run".into(),
                    at: Some(d.at(role)),
                })
            }
        }
    }
    Ok(())
}

fn progress(d: &mut Drive, imp: Option<&Implicit>) {
    let n = d.plan.windows;
    let slow = d.done[0].min(d.done[1]);
    // Log lines at every 5% of the windows.
    while d.next_progress <= 20 && slow * 20 >= d.next_progress * n {
        let its = imp.map_or(String::new(), |i| {
            format!(
                "  iterations/window mean {:.2} max {}",
                i.stats.mean(),
                i.stats.max
            )
        });
        eprintln!(
            "coupler: {:3}%  window {slow}/{n}  t = {:.6} s  wall {:.2} s{its}",
            d.next_progress * 5,
            slow as f64 * d.plan.time_window,
            d.started.elapsed().as_secs_f64()
        );
        d.next_progress += 1;
    }
}
