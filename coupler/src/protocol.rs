//! The coupling protocol: messages, their byte encoding, service names and the data-tag contract.
//!
//! This module is the contract a third-party participant implements; `docs/interface.md` says the
//! same in prose. Nothing here names the transport.
//!
//! # Services (per run id `R`)
//!
//! | service | pattern | writers -> readers | payload |
//! |---|---|---|---|
//! | `spillway/R/control` | publish-subscribe `[u8]` | coupler -> participants | [`ControlMessage`] |
//! | `spillway/R/status` | publish-subscribe `[u8]` | participants -> coupler | [`StatusMessage`] |
//! | `spillway/R/solid-to-fluid` | publish-subscribe `[f32]`, user header `[u64; 4]` | solid -> fluid | 9 f32 per interface particle |
//! | `spillway/R/fluid-to-solid` | publish-subscribe `[f32]`, user header `[u64; 4]` | fluid -> solid | 3 f32 per interface particle |
//! | `spillway/R/wake/coupler`, `.../wake/fluid`, `.../wake/solid` | event | anyone -> that party | wakes a waiting party |
//!
//! A writer sends its sample, then notifies the reader's wake service; the control publisher notifies
//! both participants, a participant's status notifies the coupler.
//!
//! # Data arrays and tags
//!
//! * solid -> fluid, per interface particle in id order: position xyz, velocity xyz, acceleration xyz
//!   (z = 0 in 2D): `9 N` f32.
//! * fluid -> solid, per interface particle in id order: force xyz, N (per metre of depth in 2D): `3 N`
//!   f32.
//! * Every data sample carries the user header [`DataHeader`] `[tag, iteration, count, role]`: the tag
//!   (see below), the iteration inside the window (always 0 for the explicit schemes), the element count
//!   and the writer's role code ([`Role::code`]). A reader takes a sample only if the tag is the one it
//!   expects and the count equals the plan's size, so stale data can never pass for fresh.
//! * Geometry (protocol version 2): right after `open`, before its first state, the solid writes the
//!   volume of each interface particle (one f32 each, m^3, m^2 per metre of depth in 2D, in id order)
//!   tagged [`GEOMETRY_TAG`]; the fluid reads it right after its own `open`, before its first state.
//! * Tags (window `n` spans `[n dt_w, (n + 1) dt_w]`):
//!   - right after `open` the solid writes its geometry, then its state tagged `first_window` (0 on
//!     a fresh run), then after window `n` tagged `n + 1`;
//!     the fluid reads tag `n` at the start of window `n`;
//!   - `serial-explicit`: the fluid writes its forces tagged `n` after window `n`; the solid reads tag
//!     `n` in window `n` (so it steps with the forces the fluid computed against its state `n`);
//!   - `parallel-explicit`: the fluid writes forces tagged 0 (of the initial state) right after `open`,
//!     then tagged `n + 1` after window `n`; the solid reads tag `n` in window `n` (the previous
//!     window's forces, so both run at once).
//!
//!   The solid's code is therefore the same for both schemes; only the fluid's write tag differs.
//!
//! # Messages
//!
//! Control and status messages are `[u8]` slices: a kind byte, then fixed fields little-endian (u32,
//! u64, f64), strings as u32 length + UTF-8. See [`ControlMessage::encode`] and
//! [`StatusMessage::encode`] for the field order.
//!
//! Sequence: each participant sends `Hello`; the coupler answers `Plan` (both) or `Refuse`; then for
//! each window `n` the coupler sends `Grant(n)` (possibly a few windows ahead), each participant sends
//! `WindowDone(n)` after the window, and `Finished` at the end. The coupler may send `Stop` at any time;
//! a participant that fails sends `Error` (best effort).
//!
//! Control kind 5 is `Save(n)` (a clean shutdown's checkpoint). The implicit schemes (scheme codes 3
//! `serial-implicit`, 4 `parallel-implicit`) add kinds 6 `Converged(n)` and 7 `Iterate(n, k)`; the
//! data header's iteration field carries `k`, and the coupler relays every state and force sample
//! (writer code [`COUPLER_WRITER`]): `docs/interface.md`, "Implicit schemes".

use crate::error::InterfaceError;

/// The protocol version this library speaks; a hello with another version is refused. Version 2 added
/// the solid's geometry sample ([`GEOMETRY_TAG`]: the interface particles' volumes).
pub const PROTOCOL_VERSION: u32 = 2;

/// The tag of the solid's one geometry sample, sent right after `open` before its first state: one f32
/// per interface particle, its volume (m^3; m^2 per metre of depth in 2D), in interface order.
pub const GEOMETRY_TAG: u64 = u64::MAX;

/// f32 per interface particle in the solid -> fluid array (position, velocity, acceleration).
pub const SOLID_FLOATS_PER_PARTICLE: usize = 9;
/// f32 per interface particle in the fluid -> solid array (force).
pub const FLUID_FLOATS_PER_PARTICLE: usize = 3;

/// A participant's role.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The fluid solver.
    Fluid,
    /// The solid solver.
    Solid,
}

impl Role {
    /// `"fluid"` or `"solid"` (also the last part of its wake service's name).
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Fluid => "fluid",
            Role::Solid => "solid",
        }
    }

    /// The other role.
    pub fn peer(self) -> Role {
        match self {
            Role::Fluid => Role::Solid,
            Role::Solid => Role::Fluid,
        }
    }

    /// Wire code: fluid 1, solid 2.
    pub fn code(self) -> u8 {
        match self {
            Role::Fluid => 1,
            Role::Solid => 2,
        }
    }

    /// The role of a wire code.
    pub fn from_code(code: u8) -> Result<Role, InterfaceError> {
        match code {
            1 => Ok(Role::Fluid),
            2 => Ok(Role::Solid),
            c => Err(InterfaceError::Protocol(format!("unknown role code {c}"))),
        }
    }

    /// f32 per interface particle in the array this role writes.
    pub fn floats_per_particle(self) -> usize {
        match self {
            Role::Fluid => FLUID_FLOATS_PER_PARTICLE,
            Role::Solid => SOLID_FLOATS_PER_PARTICLE,
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The coupling scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// Fluid window with the current solid state, then the solid's window with those forces.
    SerialExplicit,
    /// Both at once, each with the other's data from the previous window.
    ParallelExplicit,
    /// Each window iterated to convergence: the fluid with the coupler's guess of the solid's state at
    /// the window's end, then the solid with those forces; the coupler accelerates the solid's state.
    SerialImplicit,
    /// Each window iterated to convergence with both at once; the coupler accelerates both.
    ParallelImplicit,
}

impl Scheme {
    /// The case-file spelling (`"serial-explicit"`, `"parallel-explicit"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Scheme::SerialExplicit => "serial-explicit",
            Scheme::ParallelExplicit => "parallel-explicit",
            Scheme::SerialImplicit => "serial-implicit",
            Scheme::ParallelImplicit => "parallel-implicit",
        }
    }

    /// Whether windows are iterated (the participants save and restore their state).
    pub fn is_implicit(self) -> bool {
        matches!(self, Scheme::SerialImplicit | Scheme::ParallelImplicit)
    }

    fn code(self) -> u8 {
        match self {
            Scheme::SerialExplicit => 1,
            Scheme::ParallelExplicit => 2,
            Scheme::SerialImplicit => 3,
            Scheme::ParallelImplicit => 4,
        }
    }

    fn from_code(code: u8) -> Result<Scheme, InterfaceError> {
        match code {
            1 => Ok(Scheme::SerialExplicit),
            2 => Ok(Scheme::ParallelExplicit),
            3 => Ok(Scheme::SerialImplicit),
            4 => Ok(Scheme::ParallelImplicit),
            c => Err(InterfaceError::Protocol(format!("unknown scheme code {c}"))),
        }
    }
}

/// What a participant tells the coupler when it joins.
#[derive(Clone, Debug)]
pub struct Hello {
    /// Who is speaking.
    pub role: Role,
    /// 2 or 3.
    pub dimension: u32,
    /// Number of interface particles this side has; 0 = "sized by the peer" (the fluid sends 0).
    pub interface_count: u32,
    /// FNV-1a of the interface particles' stable ids (u32 LE bytes, see [`ids_hash`]); 0 when the count
    /// is 0.
    pub ids_hash: u64,
    /// Largest step, s, this participant can take stably (fluid: its window suggestion; solid: its step).
    pub stable_dt: f64,
    /// The participant's process id.
    pub pid: u32,
}

/// The coupler's answer to the hellos: how the run goes.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The scheme.
    pub scheme: Scheme,
    /// The time window `dt_w`, s.
    pub time_window: f64,
    /// Solid sub-steps per window.
    pub substeps: u32,
    /// Total windows of the run: window n spans [n dt_w, (n + 1) dt_w].
    pub windows: u64,
    /// Probes are sampled at window ends where (n + 1) % probe_every == 0, and at t = 0.
    pub probe_every: u64,
    /// Particle outputs likewise.
    pub output_every: u64,
    /// Interface particle count (from the solid's hello).
    pub interface_count: u32,
    /// Interface ids hash (from the solid's hello).
    pub ids_hash: u64,
    /// How long any wait may last, s.
    pub timeout_s: f64,
    /// The first window to step: 0, or the window a restart continues from (both participants
    /// restore their checkpoints at its start, `t = first_window dt_w`).
    pub first_window: u64,
    /// Checkpoints at window ends where (n + 1) % checkpoint_every == 0; 0 for none.
    pub checkpoint_every: u64,
}

/// What the coupler says at the start of a window.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Command {
    /// Step the window.
    Go,
    /// Stop now (finalize or exit).
    Stop {
        /// The coupler's reason.
        reason: String,
    },
    /// The run is being shut down: write a checkpoint of boundary `window` (the state now, before
    /// stepping window `window`), call [`crate::Participant::saved`], then call `begin_window` again
    /// (it answers Stop).
    Save {
        /// The boundary.
        window: u64,
    },
}

/// Where a participant's time went.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Timings {
    /// Time blocked in `read` and `begin_window`, s.
    pub wait_s: f64,
    /// Time in `write` and copying in `read`, s.
    pub exchange_s: f64,
    /// Windows ended.
    pub windows: u64,
}

/// FNV-1a (64-bit) over the ids' u32 little-endian bytes; 0 for no ids.
pub fn ids_hash(ids: impl IntoIterator<Item = u32>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut any = false;
    for id in ids {
        any = true;
        for b in id.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    if any {
        h
    } else {
        0
    }
}

/// The name of run `run_id`'s service `what` (`control`, `status`, `solid-to-fluid`,
/// `fluid-to-solid`, `wake/coupler`, `wake/fluid`, `wake/solid`).
pub fn service_name(run_id: &str, what: &str) -> String {
    format!("spillway/{run_id}/{what}")
}

/// The data service `from` writes to.
pub fn data_service(run_id: &str, from: Role) -> String {
    match from {
        Role::Solid => service_name(run_id, "solid-to-fluid"),
        Role::Fluid => service_name(run_id, "fluid-to-solid"),
    }
}

/// The wake service of a participant (`None`: the coupler's).
pub fn wake_service(run_id: &str, of: Option<Role>) -> String {
    service_name(
        run_id,
        &format!("wake/{}", of.map_or("coupler", Role::as_str)),
    )
}

/// A data sample's user header: `[tag, iteration, count, writer role code]`.
pub type DataHeader = [u64; 4];

/// Builds a data header.
pub fn data_header(tag: u64, iteration: u64, count: usize, from: Role) -> DataHeader {
    [tag, iteration, count as u64, u64::from(from.code())]
}

/// The writer code of a data sample the coupler writes (implicit schemes: the coupler relays every
/// state and force sample, accelerated; the participants read only these).
pub const COUPLER_WRITER: u64 = 3;

/// A message from the coupler to the participants.
#[derive(Clone, Debug)]
pub enum ControlMessage {
    /// The run's plan (answer to the hellos), with the coupler's pid.
    Plan {
        /// The plan.
        plan: Plan,
        /// The coupler's process id.
        coupler_pid: u32,
    },
    /// The hellos were refused.
    Refuse {
        /// Why.
        reason: String,
    },
    /// Windows up to and including `window` may be stepped.
    Grant {
        /// The last granted window.
        window: u64,
    },
    /// Stop now.
    Stop {
        /// Why.
        reason: String,
    },
    /// Write a checkpoint at window boundary `window` (the run is being shut down cleanly: the coupler
    /// granted nothing beyond `window - 1`), answer [`StatusMessage::Saved`], then wait for Stop.
    Save {
        /// The boundary: `t = window dt_w`.
        window: u64,
    },
    /// Implicit schemes: window `window` has converged; keep its end state (then outputs,
    /// checkpoint, `end_window`).
    Converged {
        /// The window.
        window: u64,
    },
    /// Implicit schemes: window `window` has not converged: restore the state saved at its start and
    /// step it again as iteration `iteration` (1, 2, ...).
    Iterate {
        /// The window.
        window: u64,
        /// The iteration to step.
        iteration: u64,
    },
}

/// A message from a participant to the coupler.
#[derive(Clone, Debug)]
pub enum StatusMessage {
    /// A participant joins.
    Hello {
        /// The protocol version it speaks.
        version: u32,
        /// Its hello.
        hello: Hello,
    },
    /// A window is done.
    WindowDone {
        /// Who.
        role: Role,
        /// The window.
        window: u64,
        /// The participant's current stable step, s.
        stable_dt: f64,
    },
    /// The participant failed.
    Error {
        /// Who.
        role: Role,
        /// What happened.
        message: String,
    },
    /// The participant wrote its checkpoint of boundary `window` (answer to Save).
    Saved {
        /// Who.
        role: Role,
        /// The boundary.
        window: u64,
    },
    /// The participant completed the run.
    Finished {
        /// Who.
        role: Role,
        /// Its timings.
        timings: Timings,
    },
}

const MAX_TEXT: usize = 2048;

#[derive(Default)]
struct Enc(Vec<u8>);

impl Enc {
    fn u8(mut self, v: u8) -> Self {
        self.0.push(v);
        self
    }
    fn u32(mut self, v: u32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(mut self, v: u64) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f64(mut self, v: f64) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn text(self, s: &str) -> Self {
        let mut end = s.len().min(MAX_TEXT);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut e = self.u32(end as u32);
        e.0.extend_from_slice(&s.as_bytes()[..end]);
        e
    }
}

struct Dec<'a> {
    bytes: &'a [u8],
    what: &'static str,
}

impl<'a> Dec<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], InterfaceError> {
        if self.bytes.len() < n {
            return Err(InterfaceError::Protocol(format!(
                "truncated {} message",
                self.what
            )));
        }
        let (a, b) = self.bytes.split_at(n);
        self.bytes = b;
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8, InterfaceError> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, InterfaceError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> Result<u64, InterfaceError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, InterfaceError> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn text(&mut self) -> Result<String, InterfaceError> {
        let n = self.u32()? as usize;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }
}

const C_PLAN: u8 = 1;
const C_REFUSE: u8 = 2;
const C_GRANT: u8 = 3;
const C_STOP: u8 = 4;
const C_SAVE: u8 = 5;
const C_CONVERGED: u8 = 6;
const C_ITERATE: u8 = 7;

const S_HELLO: u8 = 1;
const S_WINDOW_DONE: u8 = 2;
const S_ERROR: u8 = 3;
const S_FINISHED: u8 = 4;
const S_SAVED: u8 = 5;

impl ControlMessage {
    /// Bytes on the wire. Plan: kind 1, scheme u8 (1 serial, 2 parallel), time_window f64, substeps
    /// u32, windows u64, probe_every u64, output_every u64, interface_count u32, ids_hash u64,
    /// timeout_s f64, first_window u64, checkpoint_every u64, coupler_pid u32. Refuse: 2, text. Grant: 3, window u64. Stop: 4, text.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            ControlMessage::Plan { plan, coupler_pid } => Enc::default()
                .u8(C_PLAN)
                .u8(plan.scheme.code())
                .f64(plan.time_window)
                .u32(plan.substeps)
                .u64(plan.windows)
                .u64(plan.probe_every)
                .u64(plan.output_every)
                .u32(plan.interface_count)
                .u64(plan.ids_hash)
                .f64(plan.timeout_s)
                .u64(plan.first_window)
                .u64(plan.checkpoint_every)
                .u32(*coupler_pid),
            ControlMessage::Refuse { reason } => Enc::default().u8(C_REFUSE).text(reason),
            ControlMessage::Grant { window } => Enc::default().u8(C_GRANT).u64(*window),
            ControlMessage::Stop { reason } => Enc::default().u8(C_STOP).text(reason),
            ControlMessage::Save { window } => Enc::default().u8(C_SAVE).u64(*window),
            ControlMessage::Converged { window } => Enc::default().u8(C_CONVERGED).u64(*window),
            ControlMessage::Iterate { window, iteration } => {
                Enc::default().u8(C_ITERATE).u64(*window).u64(*iteration)
            }
        }
        .0
    }

    /// Parses [`ControlMessage::encode`]'s bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, InterfaceError> {
        let mut d = Dec {
            bytes,
            what: "control",
        };
        Ok(match d.u8()? {
            C_PLAN => ControlMessage::Plan {
                plan: Plan {
                    scheme: Scheme::from_code(d.u8()?)?,
                    time_window: d.f64()?,
                    substeps: d.u32()?,
                    windows: d.u64()?,
                    probe_every: d.u64()?,
                    output_every: d.u64()?,
                    interface_count: d.u32()?,
                    ids_hash: d.u64()?,
                    timeout_s: d.f64()?,
                    first_window: d.u64()?,
                    checkpoint_every: d.u64()?,
                },
                coupler_pid: d.u32()?,
            },
            C_REFUSE => ControlMessage::Refuse { reason: d.text()? },
            C_GRANT => ControlMessage::Grant { window: d.u64()? },
            C_STOP => ControlMessage::Stop { reason: d.text()? },
            C_SAVE => ControlMessage::Save { window: d.u64()? },
            C_CONVERGED => ControlMessage::Converged { window: d.u64()? },
            C_ITERATE => ControlMessage::Iterate {
                window: d.u64()?,
                iteration: d.u64()?,
            },
            k => {
                return Err(InterfaceError::Protocol(format!(
                    "unknown control message kind {k}"
                )))
            }
        })
    }
}

impl StatusMessage {
    /// Bytes on the wire. Hello: kind 1, version u32, role u8, dimension u32, interface_count u32,
    /// ids_hash u64, stable_dt f64, pid u32. WindowDone: 2, role u8, window u64, stable_dt f64. Error:
    /// 3, role u8, text. Finished: 4, role u8, wait_s f64, exchange_s f64, windows u64.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            StatusMessage::Hello { version, hello } => Enc::default()
                .u8(S_HELLO)
                .u32(*version)
                .u8(hello.role.code())
                .u32(hello.dimension)
                .u32(hello.interface_count)
                .u64(hello.ids_hash)
                .f64(hello.stable_dt)
                .u32(hello.pid),
            StatusMessage::WindowDone {
                role,
                window,
                stable_dt,
            } => Enc::default()
                .u8(S_WINDOW_DONE)
                .u8(role.code())
                .u64(*window)
                .f64(*stable_dt),
            StatusMessage::Error { role, message } => {
                Enc::default().u8(S_ERROR).u8(role.code()).text(message)
            }
            StatusMessage::Saved { role, window } => {
                Enc::default().u8(S_SAVED).u8(role.code()).u64(*window)
            }
            StatusMessage::Finished { role, timings } => Enc::default()
                .u8(S_FINISHED)
                .u8(role.code())
                .f64(timings.wait_s)
                .f64(timings.exchange_s)
                .u64(timings.windows),
        }
        .0
    }

    /// Parses [`StatusMessage::encode`]'s bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, InterfaceError> {
        let mut d = Dec {
            bytes,
            what: "status",
        };
        Ok(match d.u8()? {
            S_HELLO => {
                let version = d.u32()?;
                StatusMessage::Hello {
                    version,
                    hello: Hello {
                        role: Role::from_code(d.u8()?)?,
                        dimension: d.u32()?,
                        interface_count: d.u32()?,
                        ids_hash: d.u64()?,
                        stable_dt: d.f64()?,
                        pid: d.u32()?,
                    },
                }
            }
            S_WINDOW_DONE => StatusMessage::WindowDone {
                role: Role::from_code(d.u8()?)?,
                window: d.u64()?,
                stable_dt: d.f64()?,
            },
            S_ERROR => StatusMessage::Error {
                role: Role::from_code(d.u8()?)?,
                message: d.text()?,
            },
            S_SAVED => StatusMessage::Saved {
                role: Role::from_code(d.u8()?)?,
                window: d.u64()?,
            },
            S_FINISHED => StatusMessage::Finished {
                role: Role::from_code(d.u8()?)?,
                timings: Timings {
                    wait_s: d.f64()?,
                    exchange_s: d.f64()?,
                    windows: d.u64()?,
                },
            },
            k => {
                return Err(InterfaceError::Protocol(format!(
                    "unknown status message kind {k}"
                )))
            }
        })
    }

    /// The sender's role.
    pub fn role(&self) -> Role {
        match self {
            StatusMessage::Hello { hello, .. } => hello.role,
            StatusMessage::WindowDone { role, .. }
            | StatusMessage::Error { role, .. }
            | StatusMessage::Saved { role, .. }
            | StatusMessage::Finished { role, .. } => *role,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_round_trip() {
        let plan = Plan {
            scheme: Scheme::ParallelExplicit,
            time_window: 1e-4,
            substeps: 7,
            windows: 3000,
            probe_every: 5,
            output_every: 100,
            interface_count: 42,
            ids_hash: 0xdead_beef,
            timeout_s: 60.0,
            first_window: 3,
            checkpoint_every: 7,
        };
        let m = ControlMessage::Plan {
            plan,
            coupler_pid: 9,
        };
        match ControlMessage::decode(&m.encode()).unwrap() {
            ControlMessage::Plan { plan, coupler_pid } => {
                assert_eq!(plan.scheme, Scheme::ParallelExplicit);
                assert_eq!(plan.substeps, 7);
                assert_eq!(plan.windows, 3000);
                assert_eq!(plan.ids_hash, 0xdead_beef);
                assert_eq!(coupler_pid, 9);
            }
            other => panic!("{other:?}"),
        }
        let s = StatusMessage::Error {
            role: Role::Solid,
            message: "boom é".into(),
        };
        match StatusMessage::decode(&s.encode()).unwrap() {
            StatusMessage::Error { role, message } => {
                assert_eq!(role, Role::Solid);
                assert_eq!(message, "boom é");
            }
            other => panic!("{other:?}"),
        }
        for m in [
            ControlMessage::Converged { window: 12 },
            ControlMessage::Iterate {
                window: 12,
                iteration: 3,
            },
        ] {
            let back = ControlMessage::decode(&m.encode()).unwrap();
            assert_eq!(format!("{m:?}"), format!("{back:?}"));
        }
        assert_eq!(
            ControlMessage::Iterate {
                window: 1,
                iteration: 2
            }
            .encode()
            .len(),
            17
        );
        assert!(StatusMessage::decode(&[1, 0]).is_err());
        assert!(ControlMessage::decode(&[99]).is_err());
    }

    #[test]
    fn hash_is_fnv1a() {
        assert_eq!(ids_hash([]), 0);
        // FNV-1a 64 of the bytes 01 00 00 00 02 00 00 00 (computed independently).
        assert_eq!(ids_hash([1, 2]), 0xc9c2_8939_c996_68c6);
        assert_ne!(ids_hash([0, 1]), ids_hash([1, 0]));
    }
}
