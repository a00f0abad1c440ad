//! What can end a run early, and the clean shutdown that follows any of them.

use std::fmt;
use std::time::Duration;

use coupler::{Hub, Role};

use super::spawn::{terminate, Running};

/// How long participants get after SIGTERM before SIGKILL.
pub const KILL_GRACE: Duration = Duration::from_secs(5);

/// Where the run was when something went wrong.
#[derive(Clone, Copy, Debug)]
pub struct At {
    /// The window the participant was in (the number of windows it had completed).
    pub window: u64,
    /// Its start time, s (window * dt_w).
    pub t: f64,
}

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "in window {} (t = {:.6} s)", self.window, self.t)
    }
}

/// Why a run ended early.
#[derive(Debug)]
pub enum Fault {
    /// A participant's process ended before it finished.
    Exited {
        /// Who.
        role: Role,
        /// "exit code 3", "killed by signal 9".
        how: String,
        /// Where (None: before its hello).
        at: Option<At>,
    },
    /// No status from a participant for longer than the timeout.
    Silent {
        /// Who.
        role: Role,
        /// The timeout, s.
        seconds: f64,
        /// Where.
        at: At,
    },
    /// A participant reported an error.
    Reported {
        /// Who.
        role: Role,
        /// Its message.
        message: String,
        /// Where (None: before the plan).
        at: Option<At>,
    },
    /// The handshake failed (no hello in time, refused, transport).
    Handshake(String),
    /// A restart whose plan does not match its checkpoint (the participants were refused).
    Restart(String),
    /// An implicit scheme's failure: a window that did not converge with
    /// `coupling.require_convergence`, or interface data out of sequence.
    Coupling(String),
    /// The coupler got SIGINT or SIGTERM.
    Interrupted {
        /// The signal's name.
        signal: &'static str,
        /// Where the slower participant was.
        at: Option<At>,
    },
}

impl Fault {
    /// The summary's status ("failed: ..." or "interrupted: ...").
    pub fn status(&self) -> String {
        match self {
            Fault::Interrupted { .. } => format!("interrupted: {self}"),
            _ => format!("failed: {self}"),
        }
    }

    /// The coupler's exit code: 130 (SIGINT), 143 (SIGTERM), else 1.
    pub fn exit_code(&self) -> u8 {
        match self {
            Fault::Interrupted {
                signal: "SIGINT", ..
            } => 130,
            Fault::Interrupted { .. } => 143,
            Fault::Restart(_) => super::drive::EXIT_CASE,
            _ => 1,
        }
    }
}

fn at(a: &Option<At>, before: &str) -> String {
    a.map_or_else(|| before.to_string(), |a| a.to_string())
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::Exited { role, how, at: a } => {
                write!(
                    f,
                    "the {role} ended ({how}) {} before finishing",
                    at(a, "before its hello,")
                )
            }
            Fault::Silent {
                role,
                seconds,
                at: a,
            } => write!(
                f,
                "no status from the {role} for {seconds} s (coupling.timeout) {a}"
            ),
            Fault::Reported {
                role,
                message,
                at: a,
            } => {
                // A participant that read a NaN or infinity names its peer in the contract's wording
                // ("non-finite value received from the <peer>"): the headline names the producer.
                if let Some(producer) = non_finite_producer(message) {
                    write!(
                        f,
                        "the {producer} sent a non-finite value (noticed by the {role}): "
                    )?;
                }
                write!(
                    f,
                    "the {role} failed {}: {message}",
                    at(a, "during the handshake")
                )
            }
            Fault::Handshake(m) | Fault::Restart(m) | Fault::Coupling(m) => write!(f, "{m}"),
            Fault::Interrupted { signal, at: a } => {
                write!(
                    f,
                    "the coupler received {signal} {}",
                    at(a, "during the handshake")
                )
            }
        }
    }
}

/// The producer a participant's error message names when it read a non-finite value: the wording of
/// `InterfaceError::NonFinite` ("non-finite value received from the fluid|solid"), which
/// `docs/interface.md` asks every participant to use.
pub fn non_finite_producer(message: &str) -> Option<Role> {
    const MARK: &str = "non-finite value received from the ";
    let rest = &message[message.find(MARK)? + MARK.len()..];
    if rest.starts_with("fluid") {
        Some(Role::Fluid)
    } else if rest.starts_with("solid") {
        Some(Role::Solid)
    } else {
        None
    }
}

/// The same ending for every fault: Stop to both, SIGTERM to every participant still running, SIGKILL
/// after [`KILL_GRACE`], reap all, clean dead nodes and drop the hub (so the run's services vanish).
pub fn shutdown(hub: Option<Hub>, reason: &str, all: &mut [Running]) {
    if let Some(h) = &hub {
        let _ = h.stop(reason);
    }
    terminate(all, KILL_GRACE);
    if let Some(h) = hub {
        h.cleanup_dead_nodes();
        drop(h);
    }
}
