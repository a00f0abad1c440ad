//! A solver's side of the interface: [`Participant`].

use std::path::Path;
use std::time::{Duration, Instant};

use crate::error::InterfaceError;
use crate::protocol::{
    data_header, data_service, service_name, wake_service, Command, ControlMessage, Hello, Plan,
    Role, StatusMessage, Timings, COUPLER_WRITER, GEOMETRY_TAG, PROTOCOL_VERSION,
};
use crate::transport::{DataRx, DataTx, Link, MsgRx, MsgTx, Ring, Wake};

/// How long a wait busy-polls before it sleeps on its listener.
pub(crate) const SPIN: Duration = Duration::from_micros(20);
/// The longest single sleep of a wait; between sleeps it checks the deadline, Stop and liveness.
pub(crate) const NAP: Duration = Duration::from_millis(5);

/// The coupler's word on a window just stepped ([`Participant::window_verdict`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Keep the window's end state (always so in the explicit schemes).
    Accept,
    /// Restore the state saved at the window's start and step it again as iteration `iteration`.
    Repeat {
        /// The iteration to step (1, 2, ...).
        iteration: u64,
    },
}

/// What a solver provides so that an implicit scheme can repeat a window: an in-memory snapshot of
/// everything a window changes, taken at the window's start, and its exact restoration (so a repeated
/// iteration starts bit for bit where the first did). [`Participant::iterate_window`] drives it.
pub trait WindowState {
    /// The snapshot.
    type Snapshot;
    /// The state now (the window's start).
    fn save_window(&mut self) -> Self::Snapshot;
    /// Back to `snapshot`.
    fn restore_window(&mut self, snapshot: &Self::Snapshot);
}

/// One solver's connection to a coupled run (in the spirit of preCICE's participant API: open, write,
/// read, advance by windows, finalize).
///
/// Waits spin about 20 us on the ports, then sleep on this participant's wake service in naps of 5 ms,
/// checking between naps the deadline, the control channel (Stop) and that the coupler is alive (this
/// process's parent is the one it had at `open`).
pub struct Participant {
    role: Role,
    plan: Plan,
    control: MsgRx,
    status: MsgTx,
    data_in: DataRx,
    data_out: DataTx,
    wake: Wake,
    ring_coupler: Ring,
    ring_peer: Ring,
    parent: u32,
    /// Highest window the coupler granted.
    granted: Option<u64>,
    stop: Option<String>,
    /// A Save (clean shutdown) not yet handed to the solver.
    save: Option<u64>,
    last_ended: Option<u64>,
    /// Implicit schemes: the iteration being stepped (the data header's `iteration`).
    iteration: u64,
    /// Implicit schemes: the highest window the coupler declared converged.
    converged: Option<u64>,
    /// Implicit schemes: an Iterate `(window, iteration)` not yet handed to the solver.
    repeat: Option<(u64, u64)>,
    /// Iterations stepped in all (implicit schemes; windows in the explicit ones).
    iterations: u64,
    timings: Timings,
    timeout: Duration,
    // Dropped last: the node owns the ports' resources.
    _link: Link,
}

impl Participant {
    /// A whole participation: [`Participant::open`], then `body` with the interface and the plan, then
    /// [`Participant::finalize`] when it succeeds, or [`Participant::report_error`] with its error
    /// (so the coupler shows it) when it fails.
    pub fn take_part<T, E>(
        run_id: &str,
        hello: Hello,
        timeout: std::time::Duration,
        body: impl FnOnce(&mut Participant, &Plan) -> Result<T, E>,
    ) -> Result<T, E>
    where
        E: From<InterfaceError> + std::fmt::Display,
    {
        let (mut iface, plan) = Participant::open(run_id, hello, timeout)?;
        match body(&mut iface, &plan) {
            Ok(v) => {
                iface.finalize()?;
                Ok(v)
            }
            Err(e) => {
                iface.report_error(&format!("{e:#}"));
                Err(e)
            }
        }
    }

    /// Opens run `run_id`'s services as `hello.role`, sends the hello, waits up to `timeout` for the
    /// coupler's plan (`Err(Refused)` with its reason).
    pub fn open(
        run_id: &str,
        hello: Hello,
        timeout: Duration,
    ) -> Result<(Participant, Plan), InterfaceError> {
        Self::open_with_version(run_id, hello, PROTOCOL_VERSION, timeout)
    }

    /// As [`Participant::open`], announcing protocol version `version` (for testing a coupler's
    /// refusal of other versions; solvers use `open`).
    pub fn open_with_version(
        run_id: &str,
        hello: Hello,
        version: u32,
        timeout: Duration,
    ) -> Result<(Participant, Plan), InterfaceError> {
        let role = hello.role;
        let parent = std::os::unix::process::parent_id();
        let link = Link::new()?;
        let control = link.msg_rx(&service_name(run_id, "control"))?;
        let status = link.msg_tx(&service_name(run_id, "status"))?;
        let data_in = link.data_rx(&data_service(run_id, role.peer()))?;
        let wake = link.wake(&wake_service(run_id, Some(role)))?;
        let ring_coupler = link.ring(&wake_service(run_id, None))?;
        let ring_peer = link.ring(&wake_service(run_id, Some(role.peer())))?;

        status.send(&StatusMessage::Hello { version, hello }.encode())?;
        ring_coupler.ring()?;

        // Wait for the plan.
        let start = Instant::now();
        let mut granted = None;
        let plan = loop {
            if let Some(bytes) = control.try_recv()? {
                match ControlMessage::decode(&bytes)? {
                    ControlMessage::Plan { plan, .. } => break plan,
                    ControlMessage::Refuse { reason } => {
                        return Err(InterfaceError::Refused { reason })
                    }
                    ControlMessage::Stop { reason } => {
                        return Err(InterfaceError::Stopped { reason })
                    }
                    ControlMessage::Grant { window } => granted = Some(window),
                    ControlMessage::Save { .. } => {
                        return Err(InterfaceError::Protocol(
                            "asked to save before the plan".into(),
                        ))
                    }
                    ControlMessage::Converged { .. } | ControlMessage::Iterate { .. } => {
                        return Err(InterfaceError::Protocol(
                            "an iteration verdict before the plan".into(),
                        ))
                    }
                }
                continue;
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout {
                return Err(InterfaceError::Timeout {
                    what: "the coupler's plan".into(),
                    seconds: timeout.as_secs_f64(),
                });
            }
            if elapsed < SPIN {
                std::hint::spin_loop();
                continue;
            }
            if std::os::unix::process::parent_id() != parent {
                return Err(InterfaceError::CouplerGone);
            }
            wake.wait(NAP.min(timeout - elapsed))?;
        };
        if !(plan.timeout_s.is_finite() && plan.timeout_s > 0.0) {
            return Err(InterfaceError::Protocol(format!(
                "the plan's timeout {} s is not positive",
                plan.timeout_s
            )));
        }
        let len = plan.interface_count as usize * role.floats_per_particle();
        let data_out = link.data_tx(&data_service(run_id, role), len)?;
        let timeout = Duration::from_secs_f64(plan.timeout_s);
        let p = Participant {
            role,
            plan: plan.clone(),
            control,
            status,
            data_in,
            data_out,
            wake,
            ring_coupler,
            ring_peer,
            parent,
            granted,
            stop: None,
            save: None,
            last_ended: None,
            iteration: 0,
            converged: None,
            repeat: None,
            iterations: 0,
            timings: Timings::default(),
            timeout,
            _link: link,
        };
        Ok((p, plan))
    }

    /// This participant's role.
    pub fn role(&self) -> Role {
        self.role
    }

    /// The plan the coupler sent.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Publishes this role's interface array tagged `tag` and wakes the peer (solid: 9 f32 per
    /// interface particle: position xyz, velocity xyz, acceleration xyz, z = 0 in 2D; fluid: 3 f32 per
    /// particle: force xyz, N). Zero-copy: loan, write, send.
    pub fn write(&mut self, tag: u64, data: &[f32]) -> Result<(), InterfaceError> {
        self.write_array(tag, data, self.expected_len(self.role))
    }

    /// The solid's geometry, once, right after `open` and before its first state: the volume of each
    /// interface particle (m^3; m^2 per metre of depth in 2D), in interface order, tagged
    /// [`GEOMETRY_TAG`] (`docs/interface.md`, "Geometry"). The fluid gives each structure particle its
    /// own volume from it, so the two sides need not share a spacing.
    pub fn write_volumes(&mut self, volumes: &[f32]) -> Result<(), InterfaceError> {
        if self.role != Role::Solid {
            return Err(InterfaceError::Protocol(
                "only the solid sends the interface's volumes".into(),
            ));
        }
        self.write_array(GEOMETRY_TAG, volumes, self.plan.interface_count as usize)
    }

    /// The fluid's side of [`Participant::write_volumes`]: waits for the solid's volumes (one f32 per
    /// interface particle, each finite), right after `open` and before reading the first state.
    pub fn read_volumes(&mut self, out: &mut Vec<f32>) -> Result<(), InterfaceError> {
        if self.role != Role::Fluid {
            return Err(InterfaceError::Protocol(
                "only the fluid reads the interface's volumes".into(),
            ));
        }
        self.read_array(GEOMETRY_TAG, out, self.plan.interface_count as usize)
    }

    fn write_array(
        &mut self,
        tag: u64,
        data: &[f32],
        expected: usize,
    ) -> Result<(), InterfaceError> {
        let t0 = Instant::now();
        if data.len() != expected {
            return Err(InterfaceError::Protocol(format!(
                "the {} writes {} values tagged {tag}, the plan says {expected} ({} interface particles x {})",
                self.role,
                data.len(),
                self.plan.interface_count,
                self.role.floats_per_particle()
            )));
        }
        let iteration = if tag == GEOMETRY_TAG {
            0
        } else {
            self.iteration
        };
        self.data_out
            .send(data_header(tag, iteration, data.len(), self.role), data)?;
        if self.plan.scheme.is_implicit() {
            // the coupler relays it
            self.ring_coupler.ring()?;
        } else {
            self.ring_peer.ring()?;
        }
        self.timings.exchange_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Waits for the peer's array tagged `tag`, copies it into `out` (resized). Errors: timeout
    /// (`plan.timeout_s`), Stop received from the coupler meanwhile -> `Stopped`, coupler process gone
    /// -> `CouplerGone`, a sample with another tag or wrong length -> `Protocol`, any non-finite value
    /// -> `NonFinite`.
    pub fn read(&mut self, tag: u64, out: &mut Vec<f32>) -> Result<(), InterfaceError> {
        self.read_array(tag, out, self.expected_len(self.role.peer()))
    }

    fn read_array(
        &mut self,
        tag: u64,
        out: &mut Vec<f32>,
        expected: usize,
    ) -> Result<(), InterfaceError> {
        let peer = self.role.peer();
        let what = if tag == GEOMETRY_TAG {
            format!("the {peer}'s interface volumes")
        } else {
            format!("the {peer}'s array tagged {tag}")
        };
        let mut copy_s = 0.0;
        // Implicit schemes: every sample comes from the coupler (the peer's own, which the coupler
        // relays, are skipped: iceoryx2 keeps the order of one writer's samples, not across two),
        // states and forces of the iteration being stepped.
        let relayed = self.plan.scheme.is_implicit();
        let iteration = self.iteration;
        let result = self.wait(&what, |p| {
            if let Some(reason) = &p.stop {
                return Err(InterfaceError::Stopped {
                    reason: reason.clone(),
                });
            }
            loop {
            let got = p.data_in.try_recv(|header, payload| {
                let t0 = Instant::now();
                let [h_tag, h_iteration, h_count, from] = *header;
                if relayed && from != COUPLER_WRITER {
                    return Ok(false);
                }
                if relayed && tag != GEOMETRY_TAG && h_iteration != iteration {
                    return Err(InterfaceError::Protocol(format!(
                        "expected iteration {iteration} of the array tagged {tag}, received iteration {h_iteration}"
                    )));
                }
                if h_tag != tag {
                    return Err(InterfaceError::Protocol(format!(
                        "expected the {peer}'s array tagged {tag}, received one tagged {h_tag}"
                    )));
                }
                if payload.len() != expected || h_count as usize != expected {
                    return Err(InterfaceError::Protocol(format!(
                        "the {peer}'s array tagged {tag} has {} values (header {h_count}), expected {expected}",
                        payload.len()
                    )));
                }
                if let Some(index) = payload.iter().position(|v| !v.is_finite()) {
                    return Err(InterfaceError::NonFinite { peer, tag, index });
                }
                out.clear();
                out.extend_from_slice(payload);
                copy_s = t0.elapsed().as_secs_f64();
                Ok(true)
            })?;
            match got {
                Some(Ok(true)) => return Ok(Some(())),
                Some(Ok(false)) => {} // the peer's own sample: the next one
                Some(Err(e)) => return Err(e),
                None => {
                    p.drain_control()?;
                    return Ok(None);
                }
            }
            }
        });
        self.timings.exchange_s += copy_s;
        self.timings.wait_s -= copy_s;
        result
    }

    /// Waits until the coupler has granted window `n` (`Command::Go`) or says stop.
    pub fn begin_window(&mut self, n: u64) -> Result<Command, InterfaceError> {
        let what = format!("the coupler's grant of window {n}");
        self.wait(&what, |p| {
            p.drain_control()?;
            if let Some(reason) = &p.stop {
                return Ok(Some(Command::Stop {
                    reason: reason.clone(),
                }));
            }
            if p.granted.is_some_and(|g| g >= n) {
                return Ok(Some(Command::Go));
            }
            if let Some(window) = p.save.take() {
                if window != n {
                    return Err(InterfaceError::Protocol(format!(
                        "asked to save at window {window} while waiting to step window {n}"
                    )));
                }
                return Ok(Some(Command::Save { window }));
            }
            Ok(None)
        })
    }

    /// After stepping window `n` and writing its data: the coupler's verdict. Explicit schemes:
    /// [`Verdict::Accept`] at once. Implicit schemes: waits for Converged(`n`) (accept: then outputs,
    /// checkpoint, [`Participant::end_window`]) or Iterate(`n`, `k`) (restore the window's start and
    /// step it again; the data written and read are then tagged iteration `k`). Stop meanwhile ->
    /// `Stopped`.
    pub fn window_verdict(&mut self, n: u64) -> Result<Verdict, InterfaceError> {
        self.iterations += 1;
        if !self.plan.scheme.is_implicit() {
            return Ok(Verdict::Accept);
        }
        let what = format!("the coupler's verdict on window {n}");
        let v = self.wait(&what, |p| {
            p.drain_control()?;
            if let Some(reason) = &p.stop {
                return Err(InterfaceError::Stopped {
                    reason: reason.clone(),
                });
            }
            if let Some((window, iteration)) = p.repeat.take() {
                if window != n {
                    return Err(InterfaceError::Protocol(format!(
                        "asked to iterate window {window} while window {n} waits for its verdict"
                    )));
                }
                return Ok(Some(Verdict::Repeat { iteration }));
            }
            if p.converged.is_some_and(|c| c >= n) {
                return Ok(Some(Verdict::Accept));
            }
            Ok(None)
        })?;
        self.iteration = match v {
            Verdict::Accept => 0,
            Verdict::Repeat { iteration } => iteration,
        };
        Ok(v)
    }

    /// Steps window `n` until the coupler accepts it: `step(self, state, k)` steps iteration `k`
    /// (reads, steps, writes); in an implicit scheme `state` is saved first and restored before every
    /// further iteration ([`WindowState`]). Returns the number of iterations (1 in explicit schemes).
    pub fn iterate_window<S: WindowState, E: From<InterfaceError>>(
        &mut self,
        n: u64,
        state: &mut S,
        mut step: impl FnMut(&mut Participant, &mut S, u64) -> Result<(), E>,
    ) -> Result<u64, E> {
        let snapshot = self.plan.scheme.is_implicit().then(|| state.save_window());
        let mut k = 0;
        loop {
            step(self, state, k)?;
            match self.window_verdict(n)? {
                Verdict::Accept => return Ok(k + 1),
                Verdict::Repeat { iteration } => {
                    if let Some(s) = &snapshot {
                        state.restore_window(s);
                    }
                    k = iteration;
                }
            }
        }
    }

    /// The iteration being stepped (0 in explicit schemes and in a window's first iteration).
    pub fn iteration(&self) -> u64 {
        self.iteration
    }

    /// Iterations stepped so far, all windows (= windows in the explicit schemes).
    pub fn iterations(&self) -> u64 {
        self.iterations
    }

    /// Waits for the grant of window `n`, writing every checkpoint the coupler asks for on the way
    /// (`save(window)`, then [`Participant::saved`]); a `Stop` is an error naming its reason.
    pub fn begin_window_saving(
        &mut self,
        n: u64,
        mut save: impl FnMut(u64) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        loop {
            match self.begin_window(n)? {
                Command::Go => return Ok(()),
                Command::Stop { reason } => {
                    anyhow::bail!("stopped by the coupler before window {n}: {reason}")
                }
                Command::Save { window } => {
                    save(window)?;
                    self.saved(window)?;
                }
            }
        }
    }

    /// Reports the checkpoint of boundary `window` written (after [`Command::Save`]).
    pub fn saved(&mut self, window: u64) -> Result<(), InterfaceError> {
        self.send_status(&StatusMessage::Saved {
            role: self.role,
            window,
        })
    }

    /// Reports window `n` done, with the current stable step (monitoring).
    pub fn end_window(&mut self, n: u64, stable_dt: f64) -> Result<(), InterfaceError> {
        self.last_ended = Some(n);
        self.timings.windows += 1;
        self.send_status(&StatusMessage::WindowDone {
            role: self.role,
            window: n,
            stable_dt,
        })
    }

    /// Tells the coupler this participant failed (message shown by the coupler), best effort.
    pub fn report_error(&mut self, message: &str) {
        let _ = self.send_status(&StatusMessage::Error {
            role: self.role,
            message: message.to_string(),
        });
    }

    /// Reports completion and closes the ports (services are removed when the last user leaves).
    pub fn finalize(self) -> Result<(), InterfaceError> {
        self.send_status(&StatusMessage::Finished {
            role: self.role,
            timings: self.timings,
        })
    }

    /// Where this participant's time went so far.
    pub fn timings(&self) -> Timings {
        self.timings
    }

    /// False after Stop or after the last window was ended.
    pub fn is_coupling_ongoing(&self) -> bool {
        self.stop.is_none()
            && self.last_ended.is_none_or(|n| n + 1 < self.plan.windows)
            && self.plan.windows > 0
    }

    fn expected_len(&self, role: Role) -> usize {
        self.plan.interface_count as usize * role.floats_per_particle()
    }

    fn send_status(&self, m: &StatusMessage) -> Result<(), InterfaceError> {
        self.status.send(&m.encode())?;
        self.ring_coupler.ring()
    }

    /// Reads every pending control message into the grant / stop state.
    fn drain_control(&mut self) -> Result<(), InterfaceError> {
        while let Some(bytes) = self.control.try_recv()? {
            match ControlMessage::decode(&bytes)? {
                ControlMessage::Grant { window } => {
                    self.granted = Some(self.granted.map_or(window, |g| g.max(window)))
                }
                ControlMessage::Stop { reason } => self.stop = Some(reason),
                ControlMessage::Save { window } => self.save = Some(window),
                ControlMessage::Refuse { reason } => self.stop = Some(format!("refused: {reason}")),
                ControlMessage::Converged { window } => {
                    self.converged = Some(self.converged.map_or(window, |c| c.max(window)))
                }
                ControlMessage::Iterate { window, iteration } => {
                    self.repeat = Some((window, iteration))
                }
                ControlMessage::Plan { .. } => {
                    return Err(InterfaceError::Protocol(
                        "a second plan arrived during the run".into(),
                    ))
                }
            }
        }
        Ok(())
    }

    /// Calls `attempt` until it gives a value, spinning briefly, then napping on the wake listener;
    /// between naps checks the deadline and the coupler's liveness. Adds the time to `wait_s`.
    fn wait<T>(
        &mut self,
        what: &str,
        mut attempt: impl FnMut(&mut Self) -> Result<Option<T>, InterfaceError>,
    ) -> Result<T, InterfaceError> {
        let start = Instant::now();
        let result = loop {
            match attempt(self) {
                Ok(Some(v)) => break Ok(v),
                Ok(None) => {}
                Err(e) => break Err(e),
            }
            let elapsed = start.elapsed();
            if elapsed >= self.timeout {
                break Err(InterfaceError::Timeout {
                    what: what.to_string(),
                    seconds: self.timeout.as_secs_f64(),
                });
            }
            if elapsed < SPIN {
                std::hint::spin_loop();
                continue;
            }
            if std::os::unix::process::parent_id() != self.parent {
                break Err(InterfaceError::CouplerGone);
            }
            if let Err(e) = self.wake.wait(NAP.min(self.timeout - elapsed)) {
                break Err(e);
            }
        };
        self.timings.wait_s += start.elapsed().as_secs_f64();
        result
    }
}

/// Where a participant's part of a coupled run starts, from the plan's first window and its
/// `--restart` checkpoint: `None` for a run from window 0; the checkpoint to read and the window it
/// must hold otherwise. A checkpoint given for a plan that starts at window 0, or a plan that continues
/// without one, is refused.
pub fn restart_point(
    first_window: u64,
    restart: Option<&Path>,
) -> anyhow::Result<Option<(&Path, u64)>> {
    match (first_window, restart) {
        (0, None) => Ok(None),
        (0, Some(c)) => anyhow::bail!(
            "--restart {} given, but the coupler's plan starts at window 0",
            c.display()
        ),
        (w, None) => anyhow::bail!(
            "the coupler's plan continues from window {w}, but no --restart checkpoint was given"
        ),
        (w, Some(c)) => Ok(Some((c, w))),
    }
}

/// Refuses checkpoint `path` of window `found` for a plan that continues from `window`.
pub fn check_restart_window(path: &Path, found: Option<u64>, window: u64) -> anyhow::Result<()> {
    if found != Some(window) {
        anyhow::bail!(
            "checkpoint {} is of window {found:?}; the coupler's plan continues from window {window}",
            path.display()
        );
    }
    Ok(())
}
