//! Spillway's coupling interface: what each solver links to take part in a coupled run, and what the
//! `coupler` binary uses to drive one.
//!
//! * [`Participant`]: a solver's side (open, write, read, begin/end window, finalize), in the spirit of
//!   preCICE's participant API.
//! * [`Hub`]: the coupler's side (hellos, plan or refusal, window grants, stop, statuses).
//! * [`protocol`]: the messages, their encoding, the service names and the data-tag contract (also in
//!   `docs/interface.md`); a solver in another language implements exactly that.
//!
//! The transport is iceoryx2 shared memory (zero-copy publish-subscribe plus events to wake a waiting
//! party); only the private `transport` module names it.

pub mod acceleration;
pub mod error;
pub mod hub;
pub mod participant;
pub mod protocol;
mod transport;

pub use error::InterfaceError;
pub use hub::{check_hellos, leftover_services, new_run_id, Hellos, Hub, ReceivedHello};
pub use participant::{check_restart_window, restart_point, Participant, Verdict, WindowState};
pub use protocol::{
    ids_hash, Command, Hello, Plan, Role, Scheme, StatusMessage, Timings, GEOMETRY_TAG,
    PROTOCOL_VERSION,
};
