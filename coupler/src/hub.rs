//! The coupler's side of the interface: [`Hub`], plus run ids and the leftover-service check.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::error::InterfaceError;
use crate::participant::{NAP, SPIN};
use crate::protocol::{
    data_service, service_name, wake_service, ControlMessage, DataHeader, Hello, Plan, Role,
    StatusMessage, COUPLER_WRITER, PROTOCOL_VERSION,
};
use crate::transport::{services_containing, DataRx, DataTx, Held, Link, MsgRx, MsgTx, Ring, Wake};

/// The coupler's data ports of an implicit scheme: it reads what each participant writes and writes
/// what each reads (`docs/interface.md`, "Implicit schemes").
struct Relay {
    /// Subscribers on `solid-to-fluid` and `fluid-to-solid` (index: the writer, fluid 0, solid 1).
    rx: [DataRx; 2],
    /// Publishers to the fluid (on `solid-to-fluid`) and to the solid (on `fluid-to-solid`), made
    /// once the plan gives the size.
    tx: Option<[DataTx; 2]>,
}

/// A hello as received: the protocol version the participant speaks, and its hello.
#[derive(Clone, Debug)]
pub struct ReceivedHello {
    /// The sender's protocol version.
    pub version: u32,
    /// The hello.
    pub hello: Hello,
}

/// Both participants' hellos.
#[derive(Clone, Debug)]
pub struct Hellos {
    /// The fluid's.
    pub fluid: ReceivedHello,
    /// The solid's.
    pub solid: ReceivedHello,
}

/// The coupler's ports on one run: it creates every service of the run (so they exist before the
/// participants start, with one set of settings), publishes control messages and collects statuses.
/// Dropping it (after the participants are gone and dead nodes are cleaned) removes the run's
/// services.
pub struct Hub {
    run_id: String,
    control: MsgTx,
    status: MsgRx,
    wake: Wake,
    ring_fluid: Ring,
    ring_solid: Ring,
    _held: Vec<Held>,
    /// Statuses received while waiting for hellos, handed out by the next `poll`.
    backlog: Vec<StatusMessage>,
    relay: Option<Relay>,
    // Dropped last.
    link: Link,
}

impl Hub {
    /// Creates (or opens) run `run_id`'s services.
    pub fn create(run_id: &str) -> Result<Hub, InterfaceError> {
        let link = Link::new()?;
        let status = link.msg_rx(&service_name(run_id, "status"))?;
        let control = link.msg_tx(&service_name(run_id, "control"))?;
        let wake = link.wake(&wake_service(run_id, None))?;
        let ring_fluid = link.ring(&wake_service(run_id, Some(Role::Fluid)))?;
        let ring_solid = link.ring(&wake_service(run_id, Some(Role::Solid)))?;
        let held = vec![
            link.hold_data(&data_service(run_id, Role::Solid))?,
            link.hold_data(&data_service(run_id, Role::Fluid))?,
        ];
        Ok(Hub {
            run_id: run_id.to_string(),
            control,
            status,
            wake,
            ring_fluid,
            ring_solid,
            _held: held,
            backlog: Vec::new(),
            relay: None,
            link,
        })
    }

    /// Implicit schemes: subscribes to both data services (before the participants start, so no
    /// sample is missed).
    pub fn open_relay(&mut self) -> Result<(), InterfaceError> {
        let rx = [
            self.link
                .data_rx(&data_service(&self.run_id, Role::Fluid))?,
            self.link
                .data_rx(&data_service(&self.run_id, Role::Solid))?,
        ];
        self.relay = Some(Relay { rx, tx: None });
        Ok(())
    }

    /// Implicit schemes, once the plan is made: the publishers toward each participant.
    pub fn open_relay_writers(&mut self, interface_count: u32) -> Result<(), InterfaceError> {
        let n = interface_count as usize;
        let to_fluid = self
            .link
            .data_tx(&data_service(&self.run_id, Role::Solid), 9 * n)?;
        let to_solid = self
            .link
            .data_tx(&data_service(&self.run_id, Role::Fluid), 3 * n)?;
        match self.relay.as_mut() {
            Some(r) => {
                r.tx = Some([to_fluid, to_solid]);
                Ok(())
            }
            None => Err(InterfaceError::Protocol("the relay was not opened".into())),
        }
    }

    /// The next sample `from` wrote (its header and values), skipping the coupler's own; None when
    /// none is waiting.
    pub fn relay_recv(&self, from: Role) -> Result<Option<(DataHeader, Vec<f32>)>, InterfaceError> {
        let Some(r) = &self.relay else {
            return Ok(None);
        };
        let rx = &r.rx[role_index(from)];
        loop {
            match rx.try_recv(|h, p| (*h, p.to_vec()))? {
                Some((h, _)) if h[3] == COUPLER_WRITER => continue,
                other => return Ok(other),
            }
        }
    }

    /// Writes `data` to `to` (tagged `tag`, iteration `iteration`, writer [`COUPLER_WRITER`]) and
    /// wakes it.
    pub fn relay_send(
        &self,
        to: Role,
        tag: u64,
        iteration: u64,
        data: &[f32],
    ) -> Result<(), InterfaceError> {
        let tx = self
            .relay
            .as_ref()
            .and_then(|r| r.tx.as_ref())
            .ok_or_else(|| InterfaceError::Protocol("the relay has no writers".into()))?;
        let header = [tag, iteration, data.len() as u64, COUPLER_WRITER];
        tx[role_index(to)].send(header, data)?;
        match to {
            Role::Fluid => self.ring_fluid.ring(),
            Role::Solid => self.ring_solid.ring(),
        }
    }

    /// Tells both participants window `window` converged (implicit schemes).
    pub fn converged(&self, window: u64) -> Result<(), InterfaceError> {
        self.broadcast(&ControlMessage::Converged { window })
    }

    /// Tells both participants to step window `window` again as iteration `iteration`.
    pub fn iterate(&self, window: u64, iteration: u64) -> Result<(), InterfaceError> {
        self.broadcast(&ControlMessage::Iterate { window, iteration })
    }

    /// Sleeps until something wakes the coupler (a status or, in implicit schemes, data) or `d`.
    pub fn wait_wake(&self, d: Duration) -> Result<(), InterfaceError> {
        self.nap(d)
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// Waits up to `timeout` for one hello from each role, calling `liveness` between naps (about
    /// every 5 ms; an error from it ends the wait, e.g. "the solid exited"). A participant's error
    /// status ends it with [`InterfaceError::PeerError`]; other statuses are kept for [`Hub::poll`].
    pub fn wait_hellos(
        &mut self,
        timeout: Duration,
        mut liveness: impl FnMut() -> Result<(), InterfaceError>,
    ) -> Result<Hellos, InterfaceError> {
        let start = Instant::now();
        let mut fluid = None;
        let mut solid = None;
        loop {
            while let Some(m) = self.try_recv()? {
                match m {
                    StatusMessage::Hello { version, hello } => {
                        let slot = match hello.role {
                            Role::Fluid => &mut fluid,
                            Role::Solid => &mut solid,
                        };
                        if slot.is_some() {
                            return Err(InterfaceError::Protocol(format!(
                                "a second hello from the {}",
                                hello.role
                            )));
                        }
                        *slot = Some(ReceivedHello { version, hello });
                    }
                    StatusMessage::Error { role, message } => {
                        return Err(InterfaceError::PeerError { role, message })
                    }
                    other => self.backlog.push(other),
                }
            }
            if let (Some(f), Some(s)) = (&fluid, &solid) {
                return Ok(Hellos {
                    fluid: f.clone(),
                    solid: s.clone(),
                });
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout {
                let missing: Vec<&str> = [("fluid", fluid.is_none()), ("solid", solid.is_none())]
                    .iter()
                    .filter(|(_, m)| *m)
                    .map(|(n, _)| *n)
                    .collect();
                return Err(InterfaceError::Timeout {
                    what: format!("the hello of the {}", missing.join(" and the ")),
                    seconds: timeout.as_secs_f64(),
                });
            }
            liveness()?;
            self.nap(NAP.min(timeout - elapsed))?;
        }
    }

    /// Sends the plan to both participants.
    pub fn send_plan(&self, plan: &Plan) -> Result<(), InterfaceError> {
        self.broadcast(&ControlMessage::Plan {
            plan: plan.clone(),
            coupler_pid: std::process::id(),
        })
    }

    /// Refuses the hellos, with the reason (both participants get it).
    pub fn refuse(&self, reason: &str) -> Result<(), InterfaceError> {
        self.broadcast(&ControlMessage::Refuse {
            reason: reason.to_string(),
        })
    }

    /// Grants windows up to and including `n`.
    pub fn grant(&self, n: u64) -> Result<(), InterfaceError> {
        self.broadcast(&ControlMessage::Grant { window: n })
    }

    /// Asks both participants for a checkpoint at window boundary `window` (clean shutdown).
    pub fn save(&self, window: u64) -> Result<(), InterfaceError> {
        self.broadcast(&ControlMessage::Save { window })
    }

    /// Tells both participants to stop.
    pub fn stop(&self, reason: &str) -> Result<(), InterfaceError> {
        self.broadcast(&ControlMessage::Stop {
            reason: reason.to_string(),
        })
    }

    /// Every status that arrived, waiting up to `timeout` for the first (spin ~20 us, then naps on the
    /// wake listener). Empty when nothing came.
    pub fn poll(&mut self, timeout: Duration) -> Result<Vec<StatusMessage>, InterfaceError> {
        let mut out = std::mem::take(&mut self.backlog);
        let start = Instant::now();
        loop {
            while let Some(m) = self.try_recv()? {
                out.push(m);
            }
            if !out.is_empty() {
                return Ok(out);
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout {
                return Ok(out);
            }
            if elapsed < SPIN {
                std::hint::spin_loop();
                continue;
            }
            self.nap(NAP.min(timeout - elapsed))?;
        }
    }

    /// Removes dead processes' resources from the run's services (call after a participant died, before
    /// dropping the hub, so the services vanish).
    pub fn cleanup_dead_nodes(&self) {
        self.link.cleanup_dead_nodes();
    }

    /// Sleeps on the wake listener; a signal only ends the nap (the caller checks its flags).
    fn nap(&self, d: Duration) -> Result<(), InterfaceError> {
        match self.wake.wait(d) {
            Err(InterfaceError::Interrupted) => Ok(()),
            r => r,
        }
    }

    fn try_recv(&self) -> Result<Option<StatusMessage>, InterfaceError> {
        match self.status.try_recv()? {
            Some(bytes) => StatusMessage::decode(&bytes).map(Some),
            None => Ok(None),
        }
    }

    fn broadcast(&self, m: &ControlMessage) -> Result<(), InterfaceError> {
        self.control.send(&m.encode())?;
        self.ring_fluid.ring()?;
        self.ring_solid.ring()
    }
}

fn role_index(r: Role) -> usize {
    match r {
        Role::Fluid => 0,
        Role::Solid => 1,
    }
}

/// Checks the hellos against each other and this protocol: the same protocol version as this
/// library, equal dimensions (2 or 3), a solid with interface particles, a fluid count of 0 (sized by the
/// solid) or equal to the solid's with the same ids hash, and positive stable steps. `Err` holds every
/// reason, joined by "; " (what [`Hub::refuse`] sends).
pub fn check_hellos(h: &Hellos) -> Result<(), String> {
    let mut why = Vec::new();
    for r in [&h.fluid, &h.solid] {
        if r.version != PROTOCOL_VERSION {
            why.push(format!(
                "the {} speaks protocol version {}, this coupler speaks version {PROTOCOL_VERSION}",
                r.hello.role, r.version
            ));
        }
        if !(r.hello.stable_dt.is_finite() && r.hello.stable_dt > 0.0) {
            why.push(format!(
                "the {}'s stable step {} s is not a positive number",
                r.hello.role, r.hello.stable_dt
            ));
        }
    }
    let (f, s) = (&h.fluid.hello, &h.solid.hello);
    if f.dimension != s.dimension {
        why.push(format!(
            "dimension mismatch: the fluid is {}D, the solid {}D",
            f.dimension, s.dimension
        ));
    } else if !(f.dimension == 2 || f.dimension == 3) {
        why.push(format!("dimension {} is neither 2 nor 3", f.dimension));
    }
    if s.interface_count == 0 {
        why.push("the solid has no interface particles (interface count 0)".to_string());
    }
    if f.interface_count != 0 {
        if f.interface_count != s.interface_count {
            why.push(format!(
                "interface count mismatch: the fluid has {}, the solid {}",
                f.interface_count, s.interface_count
            ));
        } else if f.ids_hash != s.ids_hash {
            why.push(format!(
                "interface ids differ: the fluid's hash is {:#018x}, the solid's {:#018x}",
                f.ids_hash, s.ids_hash
            ));
        }
    }
    if why.is_empty() {
        Ok(())
    } else {
        Err(why.join("; "))
    }
}

/// A run id unique on this machine: the process id, the time and a per-process counter (hex).
pub fn new_run_id() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let t = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    format!("r{:x}-{:x}-{n}", std::process::id(), t)
}

/// Names of the iceoryx2 services (of every pattern) whose name contains `run_id`, after cleaning up
/// dead nodes: empty once a run has ended cleanly. A listing failure is reported as a name starting
/// with `"error: "`, so a test cannot mistake it for "nothing left".
pub fn leftover_services(run_id: &str) -> Vec<String> {
    match services_containing(&format!("/{run_id}/")) {
        Ok(v) => v,
        Err(e) => vec![format!("error: {e}")],
    }
}
