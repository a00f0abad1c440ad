//! What the two fake participants (`fake-solid`, `fake-fluid`) share: the participant command line,
//! the coupled case's shared header, fault injection, SIGTERM and the summary file.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Parser, Subcommand};
use serde::de::IgnoredAny;
use serde::Deserialize;

/// A coupled case as a fake participant reads it: the shared header and its own sections typed, the
/// rest opaque. `S` is the `[solid]` section, `FS` `[fake_solid]`, `FF` `[fake_fluid]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FakeCase<S, FS, FF> {
    /// Case name.
    pub name: String,
    /// 2 or 3.
    pub dimension: u32,
    /// End time, s.
    pub end_time: f64,
    /// Output interval, s.
    pub output_interval: f64,
    /// Probe interval, s.
    pub probe_interval: Option<f64>,
    /// Gravity (not used by the fakes).
    pub gravity: Option<Vec<f64>>,
    /// Checkpoint interval (not used by the fakes).
    pub checkpoint_interval: Option<f64>,
    /// `[fluid]` (opaque).
    pub fluid: Option<IgnoredAny>,
    /// `[solid]`.
    pub solid: Option<S>,
    /// `[fake_solid]`.
    pub fake_solid: Option<FS>,
    /// `[fake_fluid]`.
    pub fake_fluid: Option<FF>,
    /// `[coupling]` (the coupler's).
    pub coupling: Option<IgnoredAny>,
}

/// The participant command line (the contract in `docs/interface.md`).
#[derive(Parser)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Mode,
}

/// `check` or `participant`.
#[derive(Subcommand)]
pub enum Mode {
    /// Check this participant's part of a coupled case.
    Check {
        /// The case file.
        case: PathBuf,
        /// The case is a coupled one (always so for a fake).
        #[arg(long)]
        participant: bool,
        /// Overrides, `KEY=VALUE`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Take part in a coupled run (started by the coupler).
    Participant {
        /// The case file.
        case: PathBuf,
        /// The run id the coupler created.
        #[arg(long)]
        run_id: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Overrides, `KEY=VALUE`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Inject a fault: exit-at=N, abort-at=N, hang-at=N, nan-at=N or no-hello.
        #[arg(long)]
        fault: Option<String>,
        /// Continue from this checkpoint (of the plan's `first_window`).
        #[arg(long, value_name = "CKPT")]
        restart: Option<PathBuf>,
    },
}

/// A fake's `main`: `check` loads the case with `setup` and prints `who: ok` and what `describe` says;
/// `participant` parses the fault, loads the case, creates the output folder and hands over to
/// `participate`. A bad case or fault option exits 2.
pub fn fake_main<S, E: std::fmt::Display>(
    who: &str,
    setup: impl Fn(&Path, &[String]) -> Result<S, E>,
    describe: impl Fn(&S) -> String,
    participate: impl FnOnce(&S, &str, &Path, Option<Fault>, Option<&Path>) -> std::process::ExitCode,
) -> std::process::ExitCode {
    use std::process::ExitCode;
    match Cli::parse().command {
        Mode::Check { case, set, .. } => match setup(&case, &set) {
            Ok(s) => {
                eprintln!("{who}: ok{}", describe(&s));
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                ExitCode::from(2)
            }
        },
        Mode::Participant {
            case,
            run_id,
            out,
            set,
            fault,
            restart,
        } => {
            let fault = match fault.as_deref().map(Fault::parse).transpose() {
                Ok(f) => f,
                Err(e) => {
                    eprintln!("{who}: {e}");
                    return ExitCode::from(2);
                }
            };
            let s = match setup(&case, &set) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("{e}");
                    return ExitCode::from(2);
                }
            };
            let _ = std::fs::create_dir_all(&out);
            participate(&s, &run_id, &out, fault, restart.as_deref())
        }
    }
}

/// A fake's ending: `DIR/summary.json` with the status, then finalize (completed), a plain exit (stopped
/// by the coupler; 143 when interrupted) or an error report and exit 1.
pub fn finish(
    p: coupler::Participant,
    out: &Path,
    who: &str,
    result: Result<&'static str, coupler::InterfaceError>,
    term: &AtomicBool,
    summary: impl Fn(&str, coupler::Timings) -> serde_json::Value,
) -> std::process::ExitCode {
    use std::process::ExitCode;
    let timings = p.timings();
    match result {
        Ok("completed") => {
            write_summary(out, &summary("completed", timings));
            match p.finalize() {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("{who}: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Ok(status) => {
            write_summary(out, &summary(status, timings));
            ExitCode::from(if status.starts_with("interrupted") {
                143
            } else {
                0
            })
        }
        Err(e) => {
            eprintln!("{who}: {e}");
            let mut p = p;
            p.report_error(&e.to_string());
            let status = if terminated(term) {
                "interrupted: SIGTERM".to_string()
            } else {
                format!("failed: {e}")
            };
            write_summary(out, &summary(&status, timings));
            ExitCode::from(1)
        }
    }
}

/// An injected fault (for tests of the coupler).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// Exit with code 3 at the start of window N.
    Exit(u64),
    /// `std::process::abort()` at the start of window N.
    Abort(u64),
    /// Sleep forever (ignoring SIGTERM) at the start of window N.
    Hang(u64),
    /// Write NaN values in window N.
    Nan(u64),
    /// Never say hello: sleep before opening the interface (`no-hello`).
    NoHello,
}

impl Fault {
    /// Parses `exit-at=N` etc.
    pub fn parse(s: &str) -> Result<Fault, String> {
        if s == "no-hello" {
            return Ok(Fault::NoHello);
        }
        let (k, n) = s
            .split_once('=')
            .ok_or_else(|| format!("--fault {s}: expected KIND=N"))?;
        let n: u64 = n
            .parse()
            .map_err(|_| format!("--fault {s}: {n} is not a window number"))?;
        match k {
            "exit-at" => Ok(Fault::Exit(n)),
            "abort-at" => Ok(Fault::Abort(n)),
            "hang-at" => Ok(Fault::Hang(n)),
            "nan-at" => Ok(Fault::Nan(n)),
            _ => Err(format!(
                "--fault {s}: unknown kind {k} (exit-at, abort-at, hang-at, nan-at, no-hello)"
            )),
        }
    }

    /// Acts out exit/abort/hang faults due at the start of window `n`.
    pub fn at_window_start(fault: Option<Fault>, n: u64, who: &str) {
        match fault {
            Some(Fault::Exit(k)) if k == n => {
                eprintln!("{who}: injected fault: exiting with code 3 at window {n}");
                std::process::exit(3);
            }
            Some(Fault::Abort(k)) if k == n => {
                eprintln!("{who}: injected fault: aborting at window {n}");
                std::process::abort();
            }
            Some(Fault::Hang(k)) if k == n => {
                eprintln!("{who}: injected fault: hanging at window {n}");
                loop {
                    std::thread::sleep(std::time::Duration::from_secs(3600));
                }
            }
            _ => {}
        }
    }

    /// Acts out `no-hello` (before `open`).
    pub fn before_hello(fault: Option<Fault>, who: &str) {
        if fault == Some(Fault::NoHello) {
            eprintln!("{who}: injected fault: never saying hello");
            loop {
                std::thread::sleep(std::time::Duration::from_secs(3600));
            }
        }
    }

    /// Whether values written in window `n` are to be NaN.
    pub fn nan_now(fault: Option<Fault>, n: u64) -> bool {
        fault == Some(Fault::Nan(n))
    }
}

/// A SIGTERM/SIGINT flag.
pub fn term_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let _ = signal_hook::flag::register(signal_hook::consts::SIGTERM, flag.clone());
    let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, flag.clone());
    flag
}

/// Whether the flag is set.
pub fn terminated(flag: &AtomicBool) -> bool {
    flag.load(Ordering::Relaxed)
}

/// Writes `DIR/summary.json`.
pub fn write_summary(dir: &Path, value: &serde_json::Value) {
    let text = serde_json::to_string_pretty(value).unwrap_or_default();
    if let Err(e) =
        spillway_infra::io::atomic::write_atomic(&dir.join("summary.json"), text.as_bytes())
    {
        eprintln!("cannot write {}: {e}", dir.join("summary.json").display());
    }
}

/// `DIR/checkpoints/<role>_w<window as 10 digits>.ckpt`.
pub fn checkpoint_path(dir: &Path, role: &str, window: u64) -> PathBuf {
    dir.join("checkpoints")
        .join(format!("{role}_w{window:010}.ckpt"))
}

/// How many of its checkpoints a fake keeps.
pub const KEEP_CHECKPOINTS: usize = 3;

/// Writes the checkpoint of boundary `window` (JSON: `format`, `window` and the fake's `state`)
/// atomically and keeps the newest [`KEEP_CHECKPOINTS`].
pub fn write_checkpoint(
    dir: &Path,
    role: &str,
    window: u64,
    state: serde_json::Value,
) -> std::io::Result<()> {
    let cdir = dir.join("checkpoints");
    std::fs::create_dir_all(&cdir)?;
    let v = serde_json::json!({
        "format": format!("fake-{role}-checkpoint"),
        "window": window,
        "state": state,
    });
    let text = serde_json::to_string(&v).map_err(std::io::Error::other)?;
    spillway_infra::io::atomic::write_atomic(&checkpoint_path(dir, role, window), text.as_bytes())?;
    let prefix = format!("{role}_w");
    let mut windows: Vec<u64> = std::fs::read_dir(&cdir)?
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            name.strip_prefix(&prefix)?
                .strip_suffix(".ckpt")?
                .parse()
                .ok()
        })
        .collect();
    windows.sort_unstable();
    for &old in &windows[..windows.len().saturating_sub(KEEP_CHECKPOINTS)] {
        let _ = std::fs::remove_file(checkpoint_path(dir, role, old));
    }
    Ok(())
}

/// Reads a checkpoint given with `--restart` and checks it is this role's, of window `first_window`
/// (the plan's); returns its `state`. Also refuses a plan that continues without a checkpoint.
pub fn read_checkpoint(
    path: Option<&Path>,
    role: &str,
    first_window: u64,
) -> Result<Option<serde_json::Value>, String> {
    let Some(path) = path else {
        return if first_window == 0 {
            Ok(None)
        } else {
            Err(format!(
                "the plan continues at window {first_window}, but no --restart checkpoint was given"
            ))
        };
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not a checkpoint: {e}", path.display()))?;
    let format = format!("fake-{role}-checkpoint");
    if v["format"].as_str() != Some(format.as_str()) {
        return Err(format!(
            "{}: `format` is {}, not \"{format}\"",
            path.display(),
            v["format"]
        ));
    }
    if v["window"].as_u64() != Some(first_window) {
        return Err(format!(
            "{}: the checkpoint is of window {}, the plan continues at window {first_window}",
            path.display(),
            v["window"]
        ));
    }
    Ok(Some(v["state"].take()))
}

/// The probe file: created, or after a restart at `t_restart` continued (rows with `t` beyond it
/// dropped; a missing file is created).
pub fn probe_file(
    path: &Path,
    names: &[String],
    t_restart: Option<f64>,
) -> std::io::Result<spillway_infra::io::probes_csv::ProbeCsv> {
    use spillway_infra::io::probes_csv::ProbeCsv;
    match t_restart {
        Some(t) if path.is_file() => {
            // Rows are written to 10 significant digits: keep the one at the restart time itself.
            ProbeCsv::resume(path, names, t * (1.0 + 1e-8) + 1e-300).map(|(p, _, _)| p)
        }
        _ => ProbeCsv::create(path, names),
    }
}

/// Probe times: `t = 0` and the ends of windows `n` with `(n + 1) % probe_every == 0`.
pub fn probe_due(n: u64, probe_every: u64) -> bool {
    (n + 1) % probe_every.max(1) == 0
}
