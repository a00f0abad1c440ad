//! Finding, checking, starting and stopping the participant programs.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use coupler::Role;

use super::case::Resolved;

/// A participant's program and extra arguments.
#[derive(Clone, Debug)]
pub struct Program {
    /// Who it plays.
    pub role: Role,
    /// The executable (a path, or a bare name looked up on PATH).
    pub exe: PathBuf,
    /// Arguments appended to `participant` (from the case's `*_args`).
    pub extra: Vec<String>,
    /// The program and arguments that start it (the case's `*_launcher`; empty: none), for
    /// `participant` only (its `check` runs without).
    pub launcher: Vec<String>,
}

impl Program {
    /// How the run's log names it: the launcher's words, then the program.
    pub fn describe(&self) -> String {
        let mut words = self.launcher.clone();
        words.push(self.exe.display().to_string());
        words.join(" ")
    }
}

/// Resolves a participant's program: the CLI flag, else the case's `*_executable`, else the solver's
/// default name. A name with a `/` is taken relative to the case's folder (the flag's relative to the
/// working directory); a bare name is taken from the coupler's own folder if it is there, else from PATH.
pub fn program(role: Role, flag: Option<&Path>, case: &Resolved) -> Program {
    let (from_case, extra, launcher, default) = match role {
        Role::Fluid => (
            &case.fluid_executable,
            &case.fluid_args,
            &case.fluid_launcher,
            "fluid-solver",
        ),
        Role::Solid => (
            &case.solid_executable,
            &case.solid_args,
            &case.solid_launcher,
            "solid-solver",
        ),
    };
    let exe = match (flag, from_case) {
        (Some(p), _) => resolve_name(p, Path::new(".")),
        (None, Some(s)) => resolve_name(Path::new(s), &case.dir),
        (None, None) => resolve_name(Path::new(default), Path::new(".")),
    };
    Program {
        role,
        exe,
        extra: extra.clone(),
        launcher: launcher.clone(),
    }
}

fn resolve_name(p: &Path, base: &Path) -> PathBuf {
    if p.components().count() > 1 || p.is_absolute() {
        return if p.is_absolute() {
            p.to_path_buf()
        } else {
            base.join(p)
        };
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        let sibling = dir.join(p);
        if sibling.is_file() {
            return sibling;
        }
    }
    p.to_path_buf()
}

fn sets(overrides: &[String]) -> Vec<String> {
    overrides
        .iter()
        .flat_map(|s| ["--set".to_string(), s.clone()])
        .collect()
}

/// Whether `p`'s launcher (if it has one) names an executable program: a path (relative to the
/// working directory), or a name found on PATH; `Err` says which key and what is missing.
pub fn find_launcher(p: &Program) -> Result<(), String> {
    let Some(l) = p.launcher.first() else {
        return Ok(());
    };
    let path = Path::new(l);
    let is_path = path.components().count() > 1;
    let found = if is_path {
        executable(path)
    } else {
        std::env::var_os("PATH")
            .is_some_and(|dirs| std::env::split_paths(&dirs).any(|d| executable(&d.join(path))))
    };
    if found {
        return Ok(());
    }
    let what = match (is_path, path.is_file()) {
        (true, true) => "an executable file (it lacks the execute permission)",
        (true, false) => "a file",
        (false, _) => "an executable on PATH",
    };
    Err(format!(
        "coupling.{}_launcher: the launcher `{l}` is not {what} (install it, e.g. Open MPI's \
         `mpirun`, or give its path)",
        p.role.as_str(),
    ))
}

/// Whether `path` is a file the user may execute (what a shell's lookup on PATH accepts: a file
/// without an execute bit is skipped there, and `exec` refuses it).
fn executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// Runs `<exe> check CASE --participant [--set ..]`, for at most `limit`; `Err` holds what it printed
/// (or why it could not start, or that it ran too long).
pub fn check(p: &Program, case: &Resolved, limit: Duration) -> Result<(), String> {
    let mut child = Command::new(&p.exe)
        .arg("check")
        .arg(&case.path)
        .arg("--participant")
        .args(sets(&case.overrides))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run `{}`: {e}", p.exe.display()))?;
    let drain = |r: Option<Box<dyn std::io::Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            if let Some(mut r) = r {
                let _ = r.read_to_string(&mut text);
            }
            text
        })
    };
    let out = drain(child.stdout.take().map(|r| Box::new(r) as _));
    let err = drain(child.stderr.take().map(|r| Box::new(r) as _));
    let start = Instant::now();
    let status = loop {
        if let Ok(Some(s)) = child.try_wait() {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "`{} check` did not finish within {} s (coupling.timeout)",
                p.exe.display(),
                limit.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stdout = out.join().unwrap_or_default();
    let stderr = err.join().unwrap_or_default();
    if status.success() {
        return Ok(());
    }
    let mut text = stderr.trim_end().to_string();
    if text.is_empty() {
        text = stdout.trim_end().to_string();
    }
    Err(format!(
        "`{} check` failed ({}):\n{text}",
        p.exe.display(),
        describe(status)
    ))
}

/// Starts `[launcher ..] <exe> participant CASE --run-id R --out DIR [--set ..] [extra] [--restart
/// CKPT]` in its own process group (so a terminal's Ctrl-C reaches the coupler only, which then stops
/// it in order; a launcher such as `mpirun` passes the coupler's SIGTERM on to its processes).
pub fn start(
    p: &Program,
    case: &Resolved,
    run_id: &str,
    out: &Path,
    restart: Option<&Path>,
) -> Result<Child, String> {
    let mut command = match p.launcher.split_first() {
        Some((launcher, args)) => {
            let mut c = Command::new(launcher);
            c.args(args).arg(&p.exe);
            c
        }
        None => Command::new(&p.exe),
    };
    command
        .arg("participant")
        .arg(&case.path)
        .arg("--run-id")
        .arg(run_id)
        .arg("--out")
        .arg(out)
        .args(sets(&case.overrides))
        .args(&p.extra)
        .args(
            restart
                .map(|r| [std::ffi::OsStr::new("--restart"), r.as_os_str()])
                .into_iter()
                .flatten(),
        )
        .stdin(Stdio::null())
        .process_group(0)
        .spawn()
        .map_err(|e| match p.launcher.first() {
            Some(l) => format!(
                "cannot start the {}'s launcher `{l}` (coupling.{}_launcher): {e}",
                p.role,
                p.role.as_str()
            ),
            None => format!("cannot start the {} `{}`: {e}", p.role, p.exe.display()),
        })
}

/// "exit code 3", "killed by signal 9".
pub fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown exit status".to_string(),
    }
}

/// A started participant and what became of it.
pub struct Running {
    /// Who.
    pub role: Role,
    /// Its process.
    pub child: Child,
    /// Its exit status once reaped.
    pub status: Option<ExitStatus>,
}

impl Running {
    /// Reaps it if it has exited; returns the status if it has.
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status
    }

    /// SIGKILLs the rest of its process group (it leads one, [`start`]): the processes a launcher
    /// started, which its own death may leave running.
    fn kill_group(&self) {
        if let Some(pid) = rustix::process::Pid::from_raw(self.child.id() as i32) {
            let _ = rustix::process::kill_process_group(pid, rustix::process::Signal::KILL);
        }
    }

    fn signal(&self, sig: rustix::process::Signal) {
        if self.status.is_some() {
            return;
        }
        if let Some(pid) = rustix::process::Pid::from_raw(self.child.id() as i32) {
            let _ = rustix::process::kill_process(pid, sig);
        }
    }
}

/// Sends SIGTERM to every participant still running, waits up to `grace` for them, then SIGKILLs and
/// reaps the rest: no child outlives this call.
pub fn terminate(all: &mut [Running], grace: Duration) {
    for r in all.iter_mut() {
        if r.poll().is_none() {
            r.signal(rustix::process::Signal::TERM);
        }
    }
    let start = Instant::now();
    while start.elapsed() < grace && all.iter_mut().any(|r| r.poll().is_none()) {
        std::thread::sleep(Duration::from_millis(10));
    }
    for r in all.iter_mut() {
        if r.poll().is_none() {
            eprintln!(
                "coupler: the {} did not exit {:.0} s after SIGTERM; killing it",
                r.role,
                grace.as_secs_f64()
            );
            r.signal(rustix::process::Signal::KILL);
            r.kill_group();
            if let Ok(s) = r.child.wait() {
                r.status = Some(s);
            }
        }
    }
}
