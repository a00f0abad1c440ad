"""A Spillway coupling participant in Python: protocol version 2 over iceoryx2 0.10 shared memory.

This module is the Python side of ``docs/interface.md`` (the contract between the ``coupler`` and its two
participants). It needs the standard library and the ``iceoryx2`` PyPI package (0.10.x) only, and
iceoryx2 only for ``participant`` (``check`` runs without it).

Layers, from the bottom:

* the wire format: ``encode_*`` / ``decode_*`` of the control and status messages (``struct``), the data
  header ``DataHeader`` (``[u64; 4]``), ``ids_hash`` (FNV-1a 64), the service names;
* ``Participant``: one solver's connection to a run (``open``, ``write``/``read``, ``write_volumes``,
  ``begin_window``, ``saved``, ``end_window``, ``finalize``, ``report_error``), in the spirit of the Rust
  ``coupler::Participant``;
* the command line (``parse_command_line``), the case file with ``--set`` overrides (``load_case``) and a
  small checker (``Checker``), ``probes.csv`` (``ProbeFile``), ``summary.json``, checkpoints;
* ``run_solid(solver, args)``: the whole life of a solid participant around a solver object, and
  ``solid_main(build)``: the program (``check`` / ``participant``) around a case -> solver function;
  ``run_fluid`` / ``fluid_main`` the same for a fluid (its solver object: see ``run_fluid``;
  ``hydrostatic_fluid.py`` is one).

The solver object for ``run_solid`` (see ``rigid_gate.py`` for a complete one) has:

=====================================  ================================================================
``dimension``                          2 or 3
``interface_ids()``                    optional: the stable ids (u32) in exchange order; default 0..N-1
``interface_positions()``              the N reference positions (each ``dimension`` floats), m
``volumes()``                          N volumes, m^3 (m^2 per metre of depth in 2D), finite and > 0
``stable_dt()``                        its stable step, s (the hello's; finite and > 0)
``state(t)``                           9 N floats: position, velocity, acceleration per particle (z = 0
                                       in 2D) at the current time ``t`` (the driver passes ``n dt_w``)
``step(forces, dt, substeps)``         applies ``forces`` (3 N floats, N or N per metre in 2D) and
                                       advances by ``dt`` in ``substeps`` sub-steps (or more)
``probe_names()``, ``probes(t, f)``    optional: the columns of ``probes.csv`` and their values at
                                       ``t`` (after the step; at ``t = 0`` before it), ``f`` the forces
                                       of the window (at ``t = 0``: those read in window 0)
``save()`` / ``restore(obj)``          optional: its state as a JSON value / back from it (checkpoints)
``summary()``                          optional: extra keys for ``summary.json``
=====================================  ================================================================
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import re
import signal
import struct
import sys
import time
import tomllib
from array import array

# ---------------------------------------------------------------------------------------------------
# Constants of the contract (docs/interface.md, coupler/src/protocol.rs, coupler/src/transport.rs)

PROTOCOL_VERSION = 2
ROLE_FLUID = 1
ROLE_SOLID = 2
ROLE_NAMES = {ROLE_FLUID: "fluid", ROLE_SOLID: "solid"}
SCHEME_SERIAL_EXPLICIT = 1
SCHEME_PARALLEL_EXPLICIT = 2
SCHEME_NAMES = {SCHEME_SERIAL_EXPLICIT: "serial-explicit", SCHEME_PARALLEL_EXPLICIT: "parallel-explicit"}
# The implicit schemes (docs/interface.md, "Implicit schemes") need a participant that restores its state
# in memory and reads the coupler's relayed samples; this kit does not (yet) and refuses them at the plan.
IMPLICIT_SCHEMES = {3: "serial-implicit", 4: "parallel-implicit"}
#: The tag of the solid's one geometry sample (the interface volumes).
GEOMETRY_TAG = 0xFFFF_FFFF_FFFF_FFFF
#: f32 values per interface particle written by each role.
FLOATS_PER_PARTICLE = {ROLE_FLUID: 3, ROLE_SOLID: 9}

# Service settings (every one the Rust code sets; the rest is iceoryx2 0.10's default).
MSG_BUFFER = 64
MSG_MAX_PUBLISHERS = 4
MSG_MAX_SUBSCRIBERS = 4
MSG_INITIAL_LEN = 4096
DATA_BUFFER = 8  # the coupler creates the data services with 8 (room for the implicit schemes' relay)
DATA_MAX_PUBLISHERS = 2
DATA_MAX_SUBSCRIBERS = 2
MAX_NODES = 8
EVENT_MAX_NOTIFIERS = 8
EVENT_MAX_LISTENERS = 2

#: A wait busy-polls this long, then naps on its wake listener.
SPIN_S = 20e-6
#: The longest nap of a wait; between naps it checks the deadline, Stop, signals and the parent.
NAP_S = 0.005
#: Longest text in an Error (bytes, cut at a character boundary), as the Rust encoder.
MAX_TEXT = 2048

# Control kinds (coupler -> participants) and status kinds (participants -> coupler).
C_PLAN, C_REFUSE, C_GRANT, C_STOP, C_SAVE = 1, 2, 3, 4, 5
S_HELLO, S_WINDOW_DONE, S_ERROR, S_FINISHED, S_SAVED = 1, 2, 3, 4, 5

PLAN_FORMAT = "<BBdIQQQIQdQQI"  # 78 bytes
HELLO_FORMAT = "<BIBIIQdI"  # 34 bytes
WINDOW_DONE_FORMAT = "<BBQd"  # 18 bytes
ERROR_FORMAT = "<BBI"  # + text
FINISHED_FORMAT = "<BBddQ"  # 26 bytes
SAVED_FORMAT = "<BBQ"  # 10 bytes
GRANT_FORMAT = "<BQ"  # 9 bytes
SAVE_FORMAT = "<BQ"  # 9 bytes
TEXT_FORMAT = "<BI"  # Refuse, Stop: kind, u32 length, then the bytes


# ---------------------------------------------------------------------------------------------------
# Errors (the Rust `InterfaceError` variants)


class InterfaceError(Exception):
    """Anything that ends a participation."""


class Refused(InterfaceError):
    """The coupler refused the hellos (its reason)."""

    def __init__(self, reason: str):
        super().__init__(f"refused by the coupler: {reason}")
        self.reason = reason


class Stopped(InterfaceError):
    """The coupler said Stop (or a Refuse came during the run)."""

    def __init__(self, reason: str):
        super().__init__(f"stopped by the coupler: {reason}")
        self.reason = reason


class Timeout(InterfaceError):
    """A wait ran past its limit."""

    def __init__(self, what: str, seconds: float):
        super().__init__(f"timed out after {seconds:g} s waiting for {what}")


class ProtocolError(InterfaceError):
    """The peer or the coupler broke the protocol (or this side was asked to)."""

    def __init__(self, message: str):
        super().__init__(f"protocol error: {message}")


class NonFinite(InterfaceError):
    """A NaN or infinity in a data array."""

    def __init__(self, who: str, tag: int, index: int):
        # the Rust wording ("non-finite value received from the <peer> ..."): the coupler names the
        # peer as the producer in its headline (docs/interface.md, "Conformance")
        where = "received from" if who in ROLE_NAMES.values() else "written by"
        super().__init__(f"non-finite value {where} the {who} (array tagged {tag}, element {index})")
        self.index = index


class CouplerGone(InterfaceError):
    """This process's parent (the coupler) changed."""

    def __init__(self):
        super().__init__("the coupler is gone (the parent process changed)")


class Interrupted(InterfaceError):
    """A wait ended because this process got SIGTERM or SIGINT."""

    def __init__(self, signame: str):
        super().__init__(f"interrupted: {signame}")
        self.signame = signame


class TransportError(InterfaceError):
    """iceoryx2 failed."""


# ---------------------------------------------------------------------------------------------------
# Signals


_signal_received: str | None = None


def _on_signal(signum, _frame):
    global _signal_received
    if _signal_received is None:
        _signal_received = signal.Signals(signum).name


def install_signal_handlers() -> None:
    """SIGTERM and SIGINT set a flag (``signal_received()``) instead of ending the process."""
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)


def signal_received() -> str | None:
    """``"SIGTERM"`` / ``"SIGINT"`` once one came, else None."""
    return _signal_received


# ---------------------------------------------------------------------------------------------------
# Wire format


def ids_hash(ids) -> int:
    """FNV-1a 64 over the ids as u32 little-endian bytes, in exchange order; 0 for no ids."""
    h = 0xCBF29CE484222325
    anything = False
    for i in ids:
        anything = True
        for b in struct.pack("<I", i):
            h = ((h ^ b) * 0x100000001B3) & 0xFFFF_FFFF_FFFF_FFFF
    return h if anything else 0


def service_name(run_id: str, what: str) -> str:
    """``spillway/R/<what>`` (``control``, ``status``, ``solid-to-fluid``, ``fluid-to-solid``,
    ``wake/coupler``, ``wake/fluid``, ``wake/solid``)."""
    return f"spillway/{run_id}/{what}"


def data_service(run_id: str, writer_role: int) -> str:
    return service_name(run_id, "solid-to-fluid" if writer_role == ROLE_SOLID else "fluid-to-solid")


def wake_service(run_id: str, role: int | None) -> str:
    return service_name(run_id, "wake/" + (ROLE_NAMES[role] if role else "coupler"))


def peer_of(role: int) -> int:
    return ROLE_FLUID if role == ROLE_SOLID else ROLE_SOLID


def _text(s: str) -> bytes:
    b = s.encode("utf-8")
    if len(b) > MAX_TEXT:
        b = b[:MAX_TEXT].decode("utf-8", errors="ignore").encode("utf-8")
    return struct.pack("<I", len(b)) + b


def _read_text(b: bytes, offset: int, what: str) -> str:
    if len(b) < offset + 4:
        raise ProtocolError(f"truncated {what} message")
    (n,) = struct.unpack_from("<I", b, offset)
    if len(b) < offset + 4 + n:
        raise ProtocolError(f"truncated {what} message")
    return b[offset + 4 : offset + 4 + n].decode("utf-8", errors="replace")


class Plan:
    """The coupler's plan (the Plan message's fields)."""

    FIELDS = (
        "scheme time_window substeps windows probe_every output_every interface_count ids_hash "
        "timeout_s first_window checkpoint_every coupler_pid"
    ).split()

    def __init__(self, **kw):
        for f in self.FIELDS:
            setattr(self, f, kw[f])

    def as_dict(self) -> dict:
        d = {f: getattr(self, f) for f in self.FIELDS}
        d["scheme"] = SCHEME_NAMES.get(self.scheme, self.scheme)
        return d

    def __repr__(self):
        return f"Plan({self.as_dict()})"


def encode_plan(p: Plan) -> bytes:
    return struct.pack(
        PLAN_FORMAT, C_PLAN, p.scheme, p.time_window, p.substeps, p.windows, p.probe_every,
        p.output_every, p.interface_count, p.ids_hash, p.timeout_s, p.first_window,
        p.checkpoint_every, p.coupler_pid,
    )


def decode_control(b: bytes):
    """A control message as ``(kind, value)``: ``(C_PLAN, Plan)``, ``(C_REFUSE, reason)``,
    ``(C_GRANT, window)``, ``(C_STOP, reason)``, ``(C_SAVE, window)``. Trailing bytes are ignored; a
    short message or an unknown kind (the implicit schemes' Converged 6 and Iterate 7 included) is a
    ``ProtocolError``, and so is a plan of an implicit scheme (codes 3, 4), with a message naming it."""
    if not b:
        raise ProtocolError("truncated control message")
    kind = b[0]
    if kind == C_PLAN:
        if len(b) < struct.calcsize(PLAN_FORMAT):
            raise ProtocolError("truncated control message")
        v = struct.unpack_from(PLAN_FORMAT, b)
        plan = Plan(**dict(zip(Plan.FIELDS, v[1:])))
        if plan.scheme in IMPLICIT_SCHEMES:
            raise ProtocolError(
                f"the coupler's plan uses the {IMPLICIT_SCHEMES[plan.scheme]} scheme, which the Python "
                "participant kit does not support (no in-memory restore of a window yet); use "
                "coupling.scheme = \"serial-explicit\" or \"parallel-explicit\"")
        if plan.scheme not in SCHEME_NAMES:
            raise ProtocolError(f"unknown scheme code {plan.scheme}")
        return kind, plan
    if kind in (C_REFUSE, C_STOP):
        return kind, _read_text(b, 1, "control")
    if kind in (C_GRANT, C_SAVE):
        if len(b) < 9:
            raise ProtocolError("truncated control message")
        return kind, struct.unpack_from("<Q", b, 1)[0]
    raise ProtocolError(f"unknown control message kind {kind}")


def encode_hello(role, dimension, interface_count, ids_hash_, stable_dt, pid, version=PROTOCOL_VERSION):
    return struct.pack(HELLO_FORMAT, S_HELLO, version, role, dimension, interface_count, ids_hash_,
                       stable_dt, pid)


def encode_window_done(role, window, stable_dt):
    return struct.pack(WINDOW_DONE_FORMAT, S_WINDOW_DONE, role, window, stable_dt)


def encode_error(role, message):
    return struct.pack("<BB", S_ERROR, role) + _text(message)


def encode_finished(role, wait_s, exchange_s, windows):
    return struct.pack(FINISHED_FORMAT, S_FINISHED, role, wait_s, exchange_s, windows)


def encode_saved(role, window):
    return struct.pack(SAVED_FORMAT, S_SAVED, role, window)


def decode_status(b: bytes):
    """A status message as a dict with ``kind`` (for tests and tools; the coupler is the reader)."""
    if not b:
        raise ProtocolError("truncated status message")
    k = b[0]
    try:
        if k == S_HELLO:
            _, version, role, dim, count, h, dt, pid = struct.unpack_from(HELLO_FORMAT, b)
            return dict(kind="hello", version=version, role=role, dimension=dim, interface_count=count,
                        ids_hash=h, stable_dt=dt, pid=pid)
        if k == S_WINDOW_DONE:
            _, role, w, dt = struct.unpack_from(WINDOW_DONE_FORMAT, b)
            return dict(kind="window_done", role=role, window=w, stable_dt=dt)
        if k == S_ERROR:
            return dict(kind="error", role=b[1], message=_read_text(b, 2, "status"))
        if k == S_FINISHED:
            _, role, ws, es, n = struct.unpack_from(FINISHED_FORMAT, b)
            return dict(kind="finished", role=role, wait_s=ws, exchange_s=es, windows=n)
        if k == S_SAVED:
            _, role, w = struct.unpack_from(SAVED_FORMAT, b)
            return dict(kind="saved", role=role, window=w)
    except (struct.error, IndexError):
        raise ProtocolError("truncated status message") from None
    raise ProtocolError(f"unknown status message kind {k}")


class DataHeader(ctypes.Structure):
    """The data samples' user header ``[tag, iteration, count, writer role]``; iceoryx2 must see the
    Rust type name ``[u64; 4]`` (size 32, alignment 8)."""

    _fields_ = [("tag", ctypes.c_uint64), ("iteration", ctypes.c_uint64),
                ("count", ctypes.c_uint64), ("role", ctypes.c_uint64)]

    @staticmethod
    def type_name() -> str:
        return "[u64; 4]"


class Command:
    """What ``begin_window`` returns: ``GO``, ``STOP`` (with ``reason``) or ``SAVE`` (with ``window``)."""

    GO, STOP, SAVE = "go", "stop", "save"

    def __init__(self, kind, reason=None, window=None):
        self.kind, self.reason, self.window = kind, reason, window

    def __repr__(self):
        return f"Command({self.kind!r}, reason={self.reason!r}, window={self.window!r})"


# ---------------------------------------------------------------------------------------------------
# The participant


def _iox2():
    try:
        import iceoryx2 as iox2
    except ImportError as e:  # pragma: no cover
        raise TransportError(
            f"the iceoryx2 Python package (0.10.x) is not importable by {sys.executable}: {e}; "
            "install it in a venv (pip install 'iceoryx2==0.10.*') and set SPILLWAY_PYTHON"
        ) from e
    return iox2


def _tr(what: str, e: Exception) -> TransportError:
    return TransportError(f"{what}: {type(e).__name__}: {e}")


class Participant:
    """One solver's connection to a coupled run.

    ``Participant.open(...)`` opens the run's services, sends the Hello and waits for the Plan;
    ``plan`` holds it. Waits spin about 20 us, then nap on this participant's wake listener in naps of at
    most 5 ms, checking between naps the deadline (the plan's ``timeout_s``), the control channel (Stop),
    the signal flag (``Interrupted``) and the parent process (``CouplerGone``).

    ``wait_s`` / ``exchange_s`` / ``windows`` are the timings Finished reports.
    """

    def __init__(self):
        self.role = None
        self.plan = None
        self.granted = None
        self.stop_reason = None
        self.pending_save = None
        self.last_ended = None
        self.wait_s = 0.0
        self.exchange_s = 0.0
        self.windows = 0
        self.timeout_s = None
        self._closed = False

    # -- opening ------------------------------------------------------------------------------------

    @classmethod
    def open(cls, run_id: str, role: int, dimension: int, interface_count: int, ids_hash_: int,
             stable_dt: float, plan_timeout_s: float = 120.0, version: int = PROTOCOL_VERSION):
        """Opens run ``run_id``'s services as ``role``, sends the Hello (``interface_count`` and
        ``ids_hash_``: the solid's N > 0 and its hash, the fluid's 0 and 0), waits at most
        ``plan_timeout_s`` (and as long as the parent lives) for the Plan. Raises ``Refused`` /
        ``Stopped`` / ``Timeout`` / ``ProtocolError`` / ``CouplerGone`` / ``Interrupted``."""
        if not (math.isfinite(stable_dt) and stable_dt > 0):
            raise ValueError(f"stable_dt must be finite and > 0, got {stable_dt}")
        p = cls()
        p.role = role
        p.run_id = run_id
        p.parent = os.getppid()
        iox2 = _iox2()
        p._iox2 = iox2
        iox2.set_log_level(iox2.LogLevel.Error)
        try:
            p._node = (iox2.NodeBuilder.new()
                       .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
                       .create(iox2.ServiceType.Ipc))
        except Exception as e:
            raise _tr("creating the iceoryx2 node", e) from e
        peer = peer_of(role)
        # Before anything is sent: the control subscriber and the subscriber on the peer's data (with
        # history_size 0 a sample reaches only the subscribers that exist when it is sent).
        p._control_svc = p._msg_service(service_name(run_id, "control"))
        p._control = p._subscriber(p._control_svc, "control")
        p._status_svc = p._msg_service(service_name(run_id, "status"))
        p._status = p._publisher(p._status_svc, "status", MSG_INITIAL_LEN)
        p._data_in_svc = p._data_service(data_service(run_id, peer))
        p._data_in = p._subscriber(p._data_in_svc, data_service(run_id, peer))
        p._wake_svc = p._event_service(wake_service(run_id, role))
        try:
            p._wake = p._wake_svc.listener_builder().create()
        except Exception as e:
            raise _tr(f"listener on {wake_service(run_id, role)}", e) from e
        p._ring_coupler_svc = p._event_service(wake_service(run_id, None))
        p._ring_coupler = p._notifier(p._ring_coupler_svc, wake_service(run_id, None))
        p._ring_peer_svc = p._event_service(wake_service(run_id, peer))
        p._ring_peer = p._notifier(p._ring_peer_svc, wake_service(run_id, peer))
        p._data_out_svc = None
        p._data_out = None

        p._send_status(encode_hello(role, dimension, interface_count, ids_hash_, stable_dt, os.getpid(),
                                    version))
        plan = p._wait_for_plan(plan_timeout_s)
        if not (math.isfinite(plan.timeout_s) and plan.timeout_s > 0):
            raise ProtocolError(f"the plan's timeout {plan.timeout_s} s is not positive")
        p.plan = plan
        p.timeout_s = plan.timeout_s
        # After open: the data publisher, sized from the plan's count.
        out_name = data_service(run_id, role)
        p._data_out_svc = p._data_service(out_name)
        p._data_out = p._publisher(p._data_out_svc, out_name,
                                   max(1, plan.interface_count * FLOATS_PER_PARTICLE[role]))
        return p

    def _msg_service(self, name):
        iox2 = self._iox2
        try:
            return (self._node.service_builder(iox2.ServiceName.new(name))
                    .publish_subscribe(iox2.Slice[ctypes.c_uint8])
                    .subscriber_max_buffer_size(MSG_BUFFER)
                    .history_size(0)
                    .max_publishers(MSG_MAX_PUBLISHERS)
                    .max_subscribers(MSG_MAX_SUBSCRIBERS)
                    .max_nodes(MAX_NODES)
                    .open_or_create())
        except Exception as e:
            raise _tr(f"opening service {name}", e) from e

    def _data_service(self, name):
        iox2 = self._iox2
        try:
            return (self._node.service_builder(iox2.ServiceName.new(name))
                    .publish_subscribe(iox2.Slice[ctypes.c_float])
                    .user_header(DataHeader)
                    .subscriber_max_buffer_size(DATA_BUFFER)
                    .history_size(0)
                    .max_publishers(DATA_MAX_PUBLISHERS)
                    .max_subscribers(DATA_MAX_SUBSCRIBERS)
                    .max_nodes(MAX_NODES)
                    .open_or_create())
        except Exception as e:
            raise _tr(f"opening service {name}", e) from e

    def _event_service(self, name):
        iox2 = self._iox2
        try:
            return (self._node.service_builder(iox2.ServiceName.new(name))
                    .event()
                    .max_notifiers(EVENT_MAX_NOTIFIERS)
                    .max_listeners(EVENT_MAX_LISTENERS)
                    .max_nodes(MAX_NODES)
                    .open_or_create())
        except Exception as e:
            raise _tr(f"opening service {name}", e) from e

    def _publisher(self, svc, name, initial_len):
        try:
            return (svc.publisher_builder()
                    .initial_max_slice_len(initial_len)
                    .allocation_strategy(self._iox2.AllocationStrategy.PowerOfTwo)
                    .create())
        except Exception as e:
            raise _tr(f"publisher on {name}", e) from e

    def _subscriber(self, svc, name):
        try:
            return svc.subscriber_builder().create()
        except Exception as e:
            raise _tr(f"subscriber on {name}", e) from e

    def _notifier(self, svc, name):
        try:
            return svc.notifier_builder().create()
        except Exception as e:
            raise _tr(f"notifier on {name}", e) from e

    def _wait_for_plan(self, limit_s):
        start = time.monotonic()
        while True:
            b = self._try_recv_control()
            if b is not None:
                kind, v = decode_control(b)
                if kind == C_PLAN:
                    return v
                if kind == C_REFUSE:
                    raise Refused(v)
                if kind == C_STOP:
                    raise Stopped(v)
                if kind == C_GRANT:
                    self.granted = v if self.granted is None else max(self.granted, v)
                elif kind == C_SAVE:
                    raise ProtocolError("asked to save before the plan")
                continue
            elapsed = time.monotonic() - start
            if elapsed >= limit_s:
                raise Timeout("the coupler's plan", limit_s)
            if elapsed < SPIN_S:
                continue
            self._check_alive()
            self._nap(min(NAP_S, limit_s - elapsed))

    # -- transport helpers --------------------------------------------------------------------------

    def _try_recv_control(self):
        try:
            sample = self._control.receive()
        except Exception as e:
            raise _tr("receiving a message", e) from e
        if sample is None:
            return None
        try:
            payload = sample.payload()
            # u8 slice: bytes and values coincide
            return ctypes.string_at(payload.as_ptr(), sample.header.number_of_elements)
        finally:
            sample.delete()

    def _send_status(self, b: bytes):
        try:
            sample = self._status.loan_slice_uninit(len(b))
            ctypes.memmove(sample.payload().as_ptr(), b, len(b))
            sample.assume_init().send()
        except Exception as e:
            raise _tr("sending a message", e) from e
        self._notify(self._ring_coupler)

    def _notify(self, notifier):
        try:
            notifier.notify()
        except Exception as e:
            raise _tr("notifying", e) from e

    def _nap(self, seconds):
        if seconds <= 0:
            return
        try:
            self._wake.timed_wait(self._iox2.Duration.from_secs_f64(seconds))
        except Exception:
            # interrupted by a signal (or any listener failure): the end of this nap; the caller checks
            # the signal flag, the deadline and the ports
            pass

    def _check_alive(self):
        sig = signal_received()
        if sig is not None:
            raise Interrupted(sig)
        if os.getppid() != self.parent:
            raise CouplerGone()

    def _drain_control(self):
        while True:
            b = self._try_recv_control()
            if b is None:
                return
            kind, v = decode_control(b)
            if kind == C_GRANT:
                self.granted = v if self.granted is None else max(self.granted, v)
            elif kind == C_STOP:
                self.stop_reason = v
            elif kind == C_SAVE:
                self.pending_save = v
            elif kind == C_REFUSE:
                self.stop_reason = f"refused: {v}"
            elif kind == C_PLAN:
                raise ProtocolError("a second plan arrived during the run")

    def _wait(self, what, attempt):
        start = time.monotonic()
        try:
            while True:
                v = attempt()
                if v is not None:
                    return v
                elapsed = time.monotonic() - start
                if elapsed >= self.timeout_s:
                    raise Timeout(what, self.timeout_s)
                if elapsed < SPIN_S:
                    continue
                self._check_alive()
                self._nap(min(NAP_S, self.timeout_s - elapsed))
        finally:
            self.wait_s += time.monotonic() - start

    # -- data ---------------------------------------------------------------------------------------

    def _expected(self, role):
        return self.plan.interface_count * FLOATS_PER_PARTICLE[role]

    def write(self, tag: int, values) -> None:
        """Publishes this role's array tagged ``tag`` (solid: 9 N f32, fluid: 3 N f32) and wakes the
        peer. ``values``: any sequence of numbers (rounded to f32) or an ``array('f')``."""
        self._write_array(tag, values, self._expected(self.role))

    def write_volumes(self, volumes) -> None:
        """The solid's geometry: N volumes tagged ``GEOMETRY_TAG``, once, right after open."""
        if self.role != ROLE_SOLID:
            raise ProtocolError("only the solid sends the interface's volumes")
        self._write_array(GEOMETRY_TAG, volumes, self.plan.interface_count)

    def _write_array(self, tag, values, expected):
        t0 = time.monotonic()
        data = values if isinstance(values, array) and values.typecode == "f" else array("f", values)
        if len(data) != expected:
            raise ProtocolError(
                f"the {ROLE_NAMES[self.role]} writes {len(data)} values tagged {tag}, the plan says "
                f"{expected}")
        for i, v in enumerate(data):
            if not math.isfinite(v):
                raise NonFinite(f"{ROLE_NAMES[self.role]} (this process)", tag, i)
        try:
            sample = self._data_out.loan_slice_uninit(expected)
            h = sample.user_header().contents
            h.tag, h.iteration, h.count, h.role = tag, 0, expected, self.role
            addr, _ = data.buffer_info()
            ctypes.memmove(sample.payload().as_ptr(), addr, 4 * expected)
            sample.assume_init().send()
        except Exception as e:
            raise _tr("sending a data sample", e) from e
        self._notify(self._ring_peer)
        self.exchange_s += time.monotonic() - t0

    def read(self, tag: int) -> array:
        """Waits for the peer's array tagged ``tag`` (the next sample: its tag, ``count`` and length
        checked, every value finite) and returns it as ``array('f')``. A Stop meanwhile raises
        ``Stopped``."""
        return self._read_array(tag, self._expected(peer_of(self.role)))

    def read_volumes(self) -> array:
        """The fluid's read of the solid's geometry (N values tagged ``GEOMETRY_TAG``)."""
        if self.role != ROLE_FLUID:
            raise ProtocolError("only the fluid reads the interface's volumes")
        return self._read_array(GEOMETRY_TAG, self.plan.interface_count)

    def _read_array(self, tag, expected):
        peer = ROLE_NAMES[peer_of(self.role)]
        what = (f"the {peer}'s interface volumes" if tag == GEOMETRY_TAG
                else f"the {peer}'s array tagged {tag}")
        copy = [0.0]

        def attempt():
            if self.stop_reason is not None:
                raise Stopped(self.stop_reason)
            try:
                sample = self._data_in.receive()
            except Exception as e:
                raise _tr("receiving a data sample", e) from e
            if sample is None:
                self._drain_control()
                return None
            t0 = time.monotonic()
            try:
                h = sample.user_header().contents
                h_tag, h_count = h.tag, h.count
                # number_of_elements counts f32 values (payload().len() counts bytes in these bindings)
                n = sample.header.number_of_elements
                if h_tag != tag:
                    raise ProtocolError(f"expected the {peer}'s array tagged {tag}, received one tagged "
                                        f"{h_tag}")
                if n != expected or h_count != expected:
                    raise ProtocolError(f"the {peer}'s array tagged {tag} has {n} values (header "
                                        f"{h_count}), expected {expected}")
                out = array("f")
                out.frombytes(ctypes.string_at(sample.payload().as_ptr(), 4 * expected))
            finally:
                sample.delete()
            for i, v in enumerate(out):
                if not math.isfinite(v):
                    raise NonFinite(peer, tag, i)
            copy[0] = time.monotonic() - t0
            return out

        try:
            return self._wait(what, attempt)
        finally:
            self.exchange_s += copy[0]
            self.wait_s -= copy[0]

    # -- windows ------------------------------------------------------------------------------------

    def begin_window(self, n: int) -> Command:
        """Waits until window ``n`` is granted (``GO``), or the coupler says ``STOP`` (Stop or a Refuse),
        or ``SAVE`` (write the checkpoint of boundary ``n``, call ``saved(n)``, call again)."""

        def attempt():
            self._drain_control()
            if self.stop_reason is not None:
                return Command(Command.STOP, reason=self.stop_reason)
            if self.granted is not None and self.granted >= n:
                return Command(Command.GO)
            if self.pending_save is not None:
                w, self.pending_save = self.pending_save, None
                if w != n:
                    raise ProtocolError(f"asked to save at window {w} while waiting to step window {n}")
                return Command(Command.SAVE, window=w)
            return None

        return self._wait(f"the coupler's grant of window {n}", attempt)

    def saved(self, window: int) -> None:
        """Reports the checkpoint of boundary ``window`` written (after ``SAVE``)."""
        self._send_status(encode_saved(self.role, window))

    def end_window(self, n: int, stable_dt: float = 1.0) -> None:
        """WindowDone(n) (with the current stable step, for monitoring)."""
        self.last_ended = n
        self.windows += 1
        self._send_status(encode_window_done(self.role, n, stable_dt))

    def report_error(self, message: str) -> None:
        """Error with ``message`` (shown by the coupler), best effort."""
        try:
            self._send_status(encode_error(self.role, message))
        except Exception:
            pass

    def timings(self) -> dict:
        return {"wait_s": self.wait_s, "exchange_s": self.exchange_s, "windows": self.windows}

    def finalize(self) -> None:
        """Finished (``windows`` = the end_window calls of this process), then closes the ports."""
        self._send_status(encode_finished(self.role, self.wait_s, self.exchange_s, self.windows))
        self.close()

    def close(self) -> None:
        """Releases the ports and the node (the services go when their last user leaves)."""
        if self._closed:
            return
        self._closed = True
        for attr in ("_data_out", "_data_in", "_ring_peer", "_ring_coupler", "_wake", "_status",
                     "_control"):
            port = getattr(self, attr, None)
            if port is not None:
                try:
                    port.delete()
                except Exception:
                    pass
                setattr(self, attr, None)
        for attr in ("_data_out_svc", "_data_in_svc", "_ring_peer_svc", "_ring_coupler_svc",
                     "_wake_svc", "_status_svc", "_control_svc", "_node"):
            setattr(self, attr, None)


# ---------------------------------------------------------------------------------------------------
# Command line


class Args:
    """What the coupler passed: ``mode`` (``check`` / ``participant``), ``case`` (absolute path),
    ``run_id``, ``out``, ``overrides`` (the ``--set`` values in order), ``restart``, ``extra`` (anything
    else, verbatim: the case's ``coupling.solid_args``)."""

    def __init__(self, mode, case):
        self.mode, self.case = mode, case
        self.participant = False
        self.run_id = None
        self.out = None
        self.overrides = []
        self.restart = None
        self.extra = []


class UsageError(Exception):
    pass


USAGE = """usage:
  {prog} check CASE --participant [--set KEY=VALUE]...
  {prog} participant CASE --run-id R --out DIR [--set KEY=VALUE]... [extra] [--restart CKPT]"""


def parse_command_line(argv) -> Args:
    """Parses ``check CASE --participant [--set K=V]...`` or ``participant CASE --run-id R --out DIR
    [--set K=V]... [extra] [--restart CKPT]`` (``--opt=value`` is accepted too)."""
    if len(argv) < 2 or argv[0] not in ("check", "participant"):
        raise UsageError("expected `check CASE ...` or `participant CASE ...`")
    a = Args(argv[0], os.path.abspath(argv[1]))
    takes_value = {"--set", "--run-id", "--out", "--restart"}
    i = 2
    while i < len(argv):
        arg = argv[i]
        name, eq, inline = arg.partition("=")
        if name in takes_value:
            if eq:
                value = inline
                i += 1
            else:
                if i + 1 >= len(argv):
                    raise UsageError(f"{arg} needs a value")
                value = argv[i + 1]
                i += 2
            if name == "--set":
                a.overrides.append(value)
            elif name == "--run-id":
                a.run_id = value
            elif name == "--out":
                a.out = value
            else:
                a.restart = value
            continue
        if arg == "--participant":
            a.participant = True
        else:
            a.extra.append(arg)
        i += 1
    if a.mode == "participant":
        if not a.run_id or not a.out:
            raise UsageError("participant needs --run-id R and --out DIR")
        if not re.fullmatch(r"[0-9a-z-]+", a.run_id):
            raise UsageError(f"--run-id {a.run_id!r}: only [0-9a-z-] expected")
    return a


# ---------------------------------------------------------------------------------------------------
# The case file


class CaseError(Exception):
    """A case that fails its checks: ``errors`` is the list of messages."""

    def __init__(self, path, errors):
        self.path = path
        self.errors = list(errors)
        n = len(self.errors)
        super().__init__(f"{path}: {n} error{'s' if n != 1 else ''} in the case\n"
                         + "\n".join(f"  {e}" for e in self.errors))


_STEP = re.compile(r"([^\[\]]*)((?:\[\d+\])*)$")


def _split_path(key):
    steps = []
    for part in (p for p in key.split(".") if p):
        m = _STEP.match(part)
        if not m:
            steps.append(part)
            continue
        name, idx = m.group(1), m.group(2)
        if name:
            steps.append(int(name) if name.isdigit() else name)
        steps.extend(int(i) for i in re.findall(r"\[(\d+)\]", idx))
    return steps


def parse_override_value(raw: str):
    """A TOML value; text that is not one is taken as a string (as the Rust participants do)."""
    raw = raw.strip()
    try:
        doc = tomllib.loads(f"__v = {raw}")
        if list(doc) == ["__v"]:
            return doc["__v"]
    except tomllib.TOMLDecodeError:
        pass
    return raw


def apply_override(root: dict, arg: str) -> None:
    """``KEY=VALUE`` with a dotted key (``solid.blocks[0].max``) into the parsed case; missing tables are
    created; raises ``ValueError`` for a key that cannot be set."""
    key, eq, raw = arg.partition("=")
    if not eq:
        raise ValueError("expected KEY=VALUE")
    steps = _split_path(key.strip())
    if not steps:
        raise ValueError("empty key")
    value = parse_override_value(raw)
    node = root
    for n, step in enumerate(steps):
        last = n + 1 == len(steps)
        if isinstance(node, dict) and isinstance(step, str):
            if last:
                node[step] = value
                return
            node = node.setdefault(step, {})
        elif isinstance(node, list) and isinstance(step, int):
            if step >= len(node):
                raise ValueError(f"index {step} is past the end of an array of {len(node)}")
            if last:
                node[step] = value
                return
            node = node[step]
        else:
            raise ValueError(f"cannot set a key inside a {type(node).__name__}")


def load_case(path: str, overrides, own_sections=()) -> dict:
    """Reads the TOML case and applies ``overrides`` in order. An override that cannot be applied is an
    error when it names a top-level key or one of ``own_sections`` (e.g. ``("solid",)``), and ignored
    when it belongs to another participant's section (its own checks report it)."""
    try:
        with open(path, "rb") as f:
            case = tomllib.load(f)
    except OSError as e:
        raise CaseError(path, [f"cannot read the case: {e}"]) from None
    except tomllib.TOMLDecodeError as e:
        raise CaseError(path, [f"not valid TOML: {e}"]) from None
    errors = []
    for ov in overrides:
        try:
            apply_override(case, ov)
        except ValueError as e:
            first = _split_path(ov.partition("=")[0].strip())[:1]
            top = first[0] if first else ""
            if len(_split_path(ov.partition("=")[0])) <= 1 or top in own_sections:
                errors.append(f"--set {ov}: {e}")
    if errors:
        raise CaseError(path, errors)
    return case


class Checker:
    """Collects every error of a case (``key `k`: message``) and raises them at once (``finish``)."""

    def __init__(self, path):
        self.path = path
        self.errors = []

    def error(self, key, message):
        self.errors.append(f"key `{key}`: {message}")

    def number(self, key, v, unit="", required=True):
        if v is None:
            if required:
                self.error(key, "missing key (it is required)")
            return False
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.error(key, f"expected a finite number{' (' + unit + ')' if unit else ''}, got {v!r}")
            return False
        return True

    def positive(self, key, v, unit="", required=True):
        if not self.number(key, v, unit, required):
            return False
        if v <= 0:
            self.error(key, f"must be > 0, got {v}")
            return False
        return True

    def non_negative(self, key, v, unit="", required=True):
        if not self.number(key, v, unit, required):
            return False
        if v < 0:
            self.error(key, f"must be >= 0, got {v}")
            return False
        return True

    def vector(self, key, v, dim, required=True):
        if v is None:
            if required:
                self.error(key, "missing key (it is required)")
            return False
        if (not isinstance(v, list) or len(v) != dim
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
                       for x in v)):
            self.error(key, f"expected {dim} finite numbers, got {v!r}")
            return False
        return True

    def table(self, key, v):
        if v is None:
            return {}
        if not isinstance(v, dict):
            self.error(key, f"expected a table, got {v!r}")
            return {}
        return v

    def known_keys(self, prefix, table, keys):
        for k in table:
            if k not in keys:
                self.error(f"{prefix}.{k}", f"unknown key; valid keys here: {', '.join(sorted(keys))}")

    def finish(self):
        if self.errors:
            raise CaseError(self.path, self.errors)


HEADER_KEYS = {"name", "dimension", "end_time", "output_interval", "probe_interval", "gravity",
               "checkpoint_interval"}


def check_header(ck: Checker, case: dict) -> int:
    """The shared header (``name``, ``dimension``, ``end_time``, ``output_interval``,
    ``probe_interval``, ``gravity``); returns the dimension (0 when bad)."""
    name = case.get("name")
    if not isinstance(name, str) or not name.strip():
        ck.error("name", "missing or empty (a string is required)")
    dim = case.get("dimension")
    if dim not in (2, 3) or isinstance(dim, bool):
        ck.error("dimension", f"must be 2 or 3, got {dim!r}")
        dim = 0
    ck.positive("end_time", case.get("end_time"), "s")
    ck.positive("output_interval", case.get("output_interval"), "s")
    ck.positive("probe_interval", case.get("probe_interval"), "s", required=False)
    ck.positive("checkpoint_interval", case.get("checkpoint_interval"), "s", required=False)
    if dim and "gravity" in case:
        ck.vector("gravity", case.get("gravity"), dim)
    return dim


def gravity_of(case: dict, dim: int):
    """The case's gravity, 3 components (default ``[0, -9.81]`` in 2D, ``[0, 0, -9.81]`` in 3D)."""
    g = case.get("gravity")
    if g is None:
        g = [0.0, -9.81] if dim == 2 else [0.0, 0.0, -9.81]
    g = [float(x) for x in g] + [0.0] * (3 - len(g))
    return g[:3]


def lattice_box(lo, hi, dx, dim):
    """The lattice points ``min + (i + 1/2) dx`` filling the box, x fastest, exactly as
    ``sph_core::lattice::fill_box`` computes them in f32 (``min``, ``max``, ``dx`` rounded to f32;
    ``len = max - min`` and ``len / dx`` in f32; ``+ 1e-4`` and the floor in f64; each coordinate
    ``min + (i + 0.5) dx`` in f32). Returns a list of ``dim``-tuples of Python floats (exact f32 values)."""
    f = _f32
    lo32 = [f(v) for v in lo[:dim]]
    hi32 = [f(v) for v in hi[:dim]]
    dx32 = f(dx)
    counts = []
    for d in range(dim):
        length = f(hi32[d] - lo32[d])
        counts.append(max(0, math.floor(f(length / dx32) + 1e-4)))
    total = 1
    for c in counts:
        total *= c
    points = []
    for lin in range(total):
        rest = lin
        x = []
        for d in range(dim):
            i = rest % counts[d]
            rest //= counts[d]
            x.append(f(lo32[d] + f(f(i + 0.5) * dx32)))
        points.append(tuple(x))
    return points


def _f32(v: float) -> float:
    """``v`` rounded to the nearest f32 (one f32 operation on f32 inputs is exact this way: f64 holds
    the exact result of +, -, *, / of two f32 to within half an f64 ulp, and f64 has more than
    2 * 24 + 2 bits)."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


# ---------------------------------------------------------------------------------------------------
# Outputs


def format_e9(v: float) -> str:
    """As Rust's ``{:.9e}``: ``1.000000000e-3``, ``0.000000000e0``, ``-2.5e10`` -> ``-2.500000000e10``."""
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    mant, _, exp = ("%.9e" % v).partition("e")
    return f"{mant}e{int(exp)}"


class ProbeFile:
    """``DIR/probes.csv``: ``t,<names>``, one row per sample, flushed at each row. ``resume_at`` (a
    restart's time ``W dt_w``): keep the header (if it is this one) and the rows with ``t`` up to it."""

    def __init__(self, path, names, resume_at=None):
        self.path = path
        self.columns = len(names)
        header = "t," + ",".join(names) if names else "t"
        kept = [header]
        if resume_at is not None and os.path.isfile(path):
            with open(path) as f:
                lines = f.read().splitlines()
            if lines and lines[0].rstrip(",") == header.rstrip(","):
                t_max = resume_at * (1.0 + 1e-8) + 1e-300
                for line in lines[1:]:
                    cells = line.split(",")
                    if len(cells) != self.columns + 1:
                        continue
                    try:
                        t = float(cells[0])
                    except ValueError:
                        continue
                    if t <= t_max:
                        kept.append(line)
        tmp = path + ".tmp"
        with open(tmp, "w") as f:
            f.write("\n".join(kept) + "\n")
        os.replace(tmp, path)
        self._f = open(path, "a")

    def row(self, t, values):
        if len(values) != self.columns:
            raise ValueError(f"{len(values)} probe values for {self.columns} columns")
        self._f.write(",".join([format_e9(t)] + [format_e9(float(v)) for v in values]) + "\n")
        self._f.flush()

    def close(self):
        try:
            self._f.close()
        except Exception:
            pass


def write_atomic(path: str, data: bytes) -> None:
    """Writes ``path`` through a temporary file and a rename."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_summary(out_dir: str, value: dict) -> None:
    """``DIR/summary.json`` (atomically)."""
    try:
        write_atomic(os.path.join(out_dir, "summary.json"),
                     (json.dumps(value, indent=2, allow_nan=False, default=_json_default) + "\n")
                     .encode())
    except Exception as e:
        print(f"cannot write {os.path.join(out_dir, 'summary.json')}: {e}", file=sys.stderr)


def _json_default(o):
    if isinstance(o, array):
        return list(o)
    raise TypeError(f"{type(o).__name__} is not JSON")


KEEP_CHECKPOINTS = 3
CHECKPOINT_FORMAT = "spillway-python-checkpoint"


def checkpoint_path(out_dir: str, role_name: str, window: int) -> str:
    """``DIR/checkpoints/<role>_w<window as 10 digits>.ckpt``."""
    return os.path.join(out_dir, "checkpoints", f"{role_name}_w{window:010d}.ckpt")


def write_checkpoint(out_dir, role_name, window, state, keep=KEEP_CHECKPOINTS) -> str:
    """The checkpoint of boundary ``window`` (JSON: ``format``, ``role``, ``window``, the solver's
    ``state``), atomically; keeps the newest ``keep``."""
    cdir = os.path.join(out_dir, "checkpoints")
    os.makedirs(cdir, exist_ok=True)
    text = json.dumps({"format": CHECKPOINT_FORMAT, "role": role_name, "window": window,
                       "state": state}, allow_nan=False, default=_json_default)
    path = checkpoint_path(out_dir, role_name, window)
    write_atomic(path, text.encode())
    prefix = f"{role_name}_w"
    windows = []
    for name in os.listdir(cdir):
        if name.startswith(prefix) and name.endswith(".ckpt"):
            try:
                windows.append(int(name[len(prefix):-5]))
            except ValueError:
                pass
    windows.sort()
    for old in windows[:max(0, len(windows) - keep)]:
        try:
            os.remove(checkpoint_path(out_dir, role_name, old))
        except OSError:
            pass
    return path


def read_checkpoint(path, role_name, first_window):
    """The solver state of ``--restart CKPT``, checked to be this role's and of boundary
    ``first_window``; None on a fresh run. A plan continuing at ``first_window > 0`` without a
    checkpoint is refused."""
    if path is None:
        if first_window == 0:
            return None
        raise ValueError(f"the plan continues at window {first_window}, but no --restart checkpoint "
                         "was given")
    try:
        with open(path) as f:
            v = json.load(f)
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a checkpoint: {e}") from None
    if not isinstance(v, dict) or v.get("format") != CHECKPOINT_FORMAT or v.get("role") != role_name:
        raise ValueError(f"{path}: not a {role_name} checkpoint of format {CHECKPOINT_FORMAT!r}")
    if v.get("window") != first_window:
        raise ValueError(f"{path}: the checkpoint is of window {v.get('window')}, the plan continues at "
                         f"window {first_window}")
    return v.get("state")


# ---------------------------------------------------------------------------------------------------
# The solid's driver


def case_timeout(case: dict) -> float:
    """``coupling.timeout`` of the case (default 60 s)."""
    c = case.get("coupling")
    t = c.get("timeout") if isinstance(c, dict) else None
    return float(t) if isinstance(t, (int, float)) and not isinstance(t, bool) and t > 0 else 60.0


def _participate(solver, args, case, who, role, section, hello, summary_extra, hooks) -> int:
    """What ``run_solid`` and ``run_fluid`` share: the command line and case, the output folder, the
    hello and the plan, the restart checkpoint, ``probes.csv``, the window grants (Stop, Save), the
    probe, checkpoint and WindowDone schedule, every ending (summary, error report, close) and the
    final ``finalize``. ``role`` is ``ROLE_SOLID`` or ``ROLE_FLUID``, ``section`` its name (``"solid"``,
    ``"fluid"``: the case section, the checkpoint role); ``hello()`` gives the hello's interface count
    and ids hash (or, with ``args``' output folder, ``None`` and an exit code: refused before the hello);
    ``summary_extra(p)`` the role's summary entries; ``hooks(p, plan, restored, row)`` returns the
    role's ``(restore, start, window)``: ``restore()`` applies the restart checkpoint (its failure is a
    failed restart), ``start()`` runs after the plan and before window ``first_window``, ``window(w)``
    steps window ``w`` after its grant and returns a function of the probe values at its end;
    ``row(t, values)`` writes a probe row (``values`` a function, called only when there is a file)."""
    install_signal_handlers()
    if args is None:
        args = parse_command_line(sys.argv[1:])
    if args.mode != "participant":
        raise UsageError(f"run_{section} needs the `participant` command line")
    if case is None:
        try:
            case = load_case(args.case, args.overrides, own_sections=(section,))
        except CaseError:
            case = {}
    started = time.monotonic()
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    count_hash, refused = hello(out)
    if count_hash is None:
        return refused
    # the plan comes within coupling.timeout of the hellos: wait at least that, and as long as the
    # parent lives up to twice it (the Rust solvers wait 60 or 120 s)
    plan_wait = max(60.0, 2.0 * case_timeout(case or {}))
    windows_reached = 0
    p = None
    probes = None

    def summary(status):
        s = {"status": status, "participant": who, "solver": f"{who} (Python)"}
        s.update(summary_extra(p))
        s.update({"windows": windows_reached, "wall_time_s": time.monotonic() - started,
                  "timings": p.timings() if p else {"wait_s": 0.0, "exchange_s": 0.0, "windows": 0}})
        if hasattr(solver, "summary"):
            try:
                s.update(solver.summary())
            except Exception as e:  # pragma: no cover
                s["summary_error"] = str(e)
        return s

    def ending(status, code, error=None):
        if probes is not None:
            probes.close()
        if error is not None and p is not None:
            p.report_error(error)
        write_summary(out, summary(status))
        if p is not None:
            p.close()
        return code

    try:
        p = Participant.open(args.run_id, role, solver.dimension, count_hash[0], count_hash[1],
                             float(solver.stable_dt()), plan_timeout_s=plan_wait)
    except Stopped as e:
        print(f"{who}: {e}", file=sys.stderr)
        return ending("stopped by the coupler", 0)
    except Interrupted as e:
        return ending(f"interrupted: {e.signame}", 128 + getattr(signal, e.signame))
    except InterfaceError as e:
        print(f"{who}: {e}", file=sys.stderr)
        return ending(f"failed: {e}", 1)
    plan = p.plan
    dt = plan.time_window
    w0 = plan.first_window

    def row(t, values):
        if probes is not None and names:
            probes.row(t, values())

    try:
        restored = read_checkpoint(args.restart, section, w0)
        restore, start, window = hooks(p, plan, restored, row)
        if restored is not None:
            restore()
    except Exception as e:
        print(f"{who}: cannot restart: {e}", file=sys.stderr)
        return ending(f"failed: cannot restart: {e}", 1, f"cannot restart: {e}")

    names = list(solver.probe_names()) if hasattr(solver, "probe_names") else []
    try:
        probes = ProbeFile(os.path.join(out, "probes.csv"), names,
                           w0 * dt if args.restart is not None else None)
    except Exception as e:
        print(f"{who}: probes.csv: {e}", file=sys.stderr)
        probes = None

    def checkpoint(b):
        write_checkpoint(out, section, b, solver.save() if hasattr(solver, "save") else None)

    try:
        start()
        windows_reached = w0
        for w in range(w0, plan.windows):
            sig = signal_received()
            if sig is not None:
                return ending(f"interrupted: {sig}", 128 + getattr(signal, sig))
            while True:
                cmd = p.begin_window(w)
                if cmd.kind == Command.GO:
                    break
                if cmd.kind == Command.STOP:
                    print(f"{who}: stopped by the coupler: {cmd.reason}", file=sys.stderr)
                    return ending("stopped by the coupler", 0)
                checkpoint(cmd.window)  # SAVE: the state now, boundary w
                p.saved(cmd.window)
            values = window(w)
            if (w + 1) % max(1, plan.probe_every) == 0:
                row((w + 1) * dt, values)
            if plan.checkpoint_every > 0 and (w + 1) % plan.checkpoint_every == 0:
                try:
                    checkpoint(w + 1)
                except Exception as e:
                    print(f"{who}: cannot write the checkpoint of window {w + 1}: {e}", file=sys.stderr)
            p.end_window(w, float(solver.stable_dt()))
            windows_reached = w + 1
    except Stopped as e:
        # a Stop seen during a read
        print(f"{who}: {e}", file=sys.stderr)
        return ending("stopped by the coupler", 0)
    except Interrupted as e:
        return ending(f"interrupted: {e.signame}", 128 + getattr(signal, e.signame))
    except CouplerGone as e:
        print(f"{who}: {e}", file=sys.stderr)
        return ending(f"failed: {e}", 1)
    except Exception as e:
        msg = str(e) if isinstance(e, InterfaceError) else f"{type(e).__name__}: {e}"
        print(f"{who}: {msg}", file=sys.stderr)
        return ending(f"failed: {msg}", 1, msg)

    if probes is not None:
        probes.close()
        probes = None
    write_summary(out, summary("completed"))
    try:
        p.finalize()
    except InterfaceError as e:
        print(f"{who}: {e}", file=sys.stderr)
        return 1
    return 0


def run_solid(solver, args: Args | None = None, case: dict | None = None,
              who: str = "python-solid") -> int:
    """The whole participation of a solid around ``solver`` (see the module's docstring); returns the
    exit code: 0 completed or stopped by the coupler, 143/130 after SIGTERM/SIGINT, 1 on a failure.
    ``args``: the ``participant`` command line (default: parsed from ``sys.argv``); ``case``: the parsed
    case (for ``coupling.timeout``; default: loaded from ``args.case``)."""
    positions = solver.interface_positions()
    n = len(positions)
    ids = list(solver.interface_ids()) if hasattr(solver, "interface_ids") else list(range(n))

    def hello(out):
        if len(ids) != n or n == 0:
            print(f"{who}: {n} interface particles and {len(ids)} ids", file=sys.stderr)
            write_summary(out, {"status": "failed: no interface particles", "participant": who})
            return None, 1
        return (n, ids_hash(ids)), None

    def summary_extra(p):
        return {"particles": n, "dx": getattr(solver, "dx", None), "interface_particles": n}

    def hooks(p, plan, restored, row):
        dt = plan.time_window
        w0 = plan.first_window

        def restore():
            if not hasattr(solver, "restore"):
                raise ValueError("this solver cannot restore a checkpoint")
            solver.restore(restored)

        def start():
            p.write_volumes(solver.volumes())
            p.write(w0, solver.state(w0 * dt))

        def window(w):
            forces = p.read(w)
            if w == 0:
                # the row at t = 0 (a fresh run only): the initial state, the forces read in window 0
                row(0.0, lambda: solver.probes(0.0, forces))
            solver.step(forces, dt, plan.substeps)
            t_end = (w + 1) * dt
            p.write(w + 1, solver.state(t_end))
            return lambda: solver.probes(t_end, forces)

        return restore, start, window

    return _participate(solver, args, case, who, ROLE_SOLID, "solid", hello, summary_extra, hooks)


def run_fluid(solver, args: Args | None = None, case: dict | None = None,
              who: str = "python-fluid") -> int:
    """The whole participation of a fluid around ``solver``; returns the exit code as ``run_solid``.

    The solver object has ``dimension``, ``stable_dt()`` (the window it suggests, s: the hello's),
    ``start(volumes, state)`` (once, with the solid's geometry, N volumes, and its state of
    ``first_window``, 9 N floats), ``step(state, t, dt)`` (window ``[t, t + dt]`` with the solid at
    ``state``, tagged by the window's start), ``forces()`` (3 N floats, N or N per metre in 2D: what it
    sends now), and optionally ``probe_names()`` / ``probes(t)``, ``save()`` / ``restore(obj)``
    (checkpoints ``DIR/checkpoints/fluid_w<10 digits>.ckpt``), ``summary()``.

    The order is the contract's (docs/interface.md, "Data arrays and tags"): after the plan the geometry
    and the solid's state tagged ``first_window`` W (as ``fluid-solver``), ``start``; parallel-explicit:
    ``forces()`` tagged W. Window n: the grant (Stop, Save), for n > W the solid's state tagged n,
    ``step``, ``forces()`` tagged n (serial) or n + 1 (parallel), probes, checkpoint, WindowDone."""
    def hello(out):
        # the fluid's hello: count 0 and hash 0 ("sized by the solid"), as both Rust fluids
        return (0, 0), None

    def summary_extra(p):
        return {"interface_particles": p.plan.interface_count if p and p.plan else None}

    def hooks(p, plan, restored, row):
        dt = plan.time_window
        w0 = plan.first_window
        parallel = plan.scheme == SCHEME_PARALLEL_EXPLICIT
        state = None

        def restore():
            # applied in start(), once the solid's geometry is known
            if not hasattr(solver, "restore"):
                raise ValueError("this fluid cannot restore a checkpoint")

        def start():
            nonlocal state
            volumes = p.read_volumes()
            state = p.read(w0)
            solver.start(volumes, state)
            if restored is not None:
                solver.restore(restored)
            if w0 == 0:
                row(0.0, lambda: solver.probes(0.0))
            if parallel:
                p.write(w0, solver.forces())

        def window(w):
            nonlocal state
            if w > w0:
                state = p.read(w)
            solver.step(state, w * dt, dt)
            p.write(w + 1 if parallel else w, solver.forces())
            t_end = (w + 1) * dt
            return lambda: solver.probes(t_end)

        return restore, start, window

    return _participate(solver, args, case, who, ROLE_FLUID, "fluid", hello, summary_extra, hooks)


def solid_main(build, who: str, argv=None, accepts_extra: bool = False) -> int:
    """The program around ``build(case, args) -> solver`` (raising ``CaseError``): ``check`` prints
    ``<who>: ok, ...`` and exits 0 (2 with the errors on stderr); ``participant`` runs ``run_solid``.
    Arguments beyond the contract's (``coupling.solid_args``) are refused unless ``accepts_extra``
    (then ``build`` finds them in ``args.extra``)."""
    return _main(build, who, "solid", run_solid, argv, accepts_extra)


def fluid_main(build, who: str, argv=None, accepts_extra: bool = False) -> int:
    """``solid_main`` for a fluid: ``check`` or ``run_fluid`` around ``build(case, args) -> solver``
    (``coupling.fluid_args`` are the extra arguments)."""
    return _main(build, who, "fluid", run_fluid, argv, accepts_extra)


def _main(build, who, section, run, argv, accepts_extra) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = parse_command_line(argv)
        if args.extra and not accepts_extra:
            raise UsageError(f"unexpected arguments {args.extra} (coupling.{section}_args?)")
    except UsageError as e:
        print(f"{who}: {e}\n{USAGE.format(prog=who)}", file=sys.stderr)
        return 2
    if args.mode == "participant":
        install_signal_handlers()  # before anything slow (the case, iceoryx2)
    try:
        case = load_case(args.case, args.overrides, own_sections=(section,))
        solver = build(case, args)
    except CaseError as e:
        print(str(e), file=sys.stderr)
        if args.mode == "participant" and args.out:
            os.makedirs(args.out, exist_ok=True)
            write_summary(args.out, {"status": f"failed: {e.errors[0] if e.errors else e}",
                                     "participant": who})
        return 2
    if args.mode == "check":
        describe = solver.describe() if hasattr(solver, "describe") else ""
        print(f"{who}: ok{describe}", file=sys.stderr)
        return 0
    return run(solver, args, case, who)


# ---------------------------------------------------------------------------------------------------
# Self-test of the wire format (no iceoryx2 needed): python3 spillway_participant.py


def _selftest() -> int:
    checks = [
        ("ids_hash([])", ids_hash([]), 0),
        ("ids_hash([1, 2])", ids_hash([1, 2]), 0xC9C28939C99668C6),
        ("ids_hash(0..=2)", ids_hash(range(3)), 0x756241E1BE8C9396),
        ("ids_hash(0..=99)", ids_hash(range(100)), 0x3CEA9F2D76102AA5),
        ("Plan bytes", struct.calcsize(PLAN_FORMAT), 78),
        ("Hello bytes", struct.calcsize(HELLO_FORMAT), 34),
        ("WindowDone bytes", struct.calcsize(WINDOW_DONE_FORMAT), 18),
        ("Finished bytes", struct.calcsize(FINISHED_FORMAT), 26),
        ("Saved bytes", struct.calcsize(SAVED_FORMAT), 10),
        ("Error bytes", len(encode_error(ROLE_SOLID, "ab")), 8),
        ("DataHeader size", ctypes.sizeof(DataHeader), 32),
        ("DataHeader alignment", ctypes.alignment(DataHeader), 8),
        ("format_e9(1e-3)", format_e9(1e-3), "1.000000000e-3"),
        ("format_e9(0)", format_e9(0.0), "0.000000000e0"),
        ("format_e9(-2.5e10)", format_e9(-2.5e10), "-2.500000000e10"),
        ("lattice count", len(lattice_box([0.0, 0.0], [0.146, 0.292], 0.002, 2)), 73 * 146),
        ("override path", _split_path("fluid.blocks[0].max"), ["fluid", "blocks", 0, "max"]),
        ("override value", parse_override_value("[0.2, 0.3]"), [0.2, 0.3]),
        ("override string", parse_override_value("continuity"), "continuity"),
    ]
    plan = Plan(scheme=2, time_window=1e-4, substeps=7, windows=3000, probe_every=5, output_every=100,
                interface_count=42, ids_hash=0xDEADBEEF, timeout_s=60.0, first_window=3,
                checkpoint_every=7, coupler_pid=9)
    kind, back = decode_control(encode_plan(plan) + b"trailing")
    checks.append(("Plan round trip", (kind, back.as_dict()), (C_PLAN, plan.as_dict())))
    checks.append(("Stop text", decode_control(struct.pack("<BI", C_STOP, 2) + b"ok"), (C_STOP, "ok")))
    for kind in (6, 7, 99):
        try:
            decode_control(bytes([kind]))
            checks.append((f"kind {kind} refused", False, True))
        except ProtocolError:
            pass
    try:
        decode_control(encode_plan(plan)[:40])
        checks.append(("short Plan refused", False, True))
    except ProtocolError:
        pass
    for code, name in IMPLICIT_SCHEMES.items():
        raw = bytearray(encode_plan(plan))
        raw[1] = code
        try:
            decode_control(bytes(raw))
            checks.append((f"{name} plan refused", False, True))
        except ProtocolError as e:
            checks.append((f"{name} plan refused by name", name in str(e), True))
    bad = [(name, got, want) for name, got, want in checks if got != want]
    for name, got, want in bad:
        print(f"selftest: {name}: got {got!r}, expected {want!r}", file=sys.stderr)
    print(f"selftest: {len(checks) - len(bad)} of {len(checks)} checks passed", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(_selftest())
