//! The shared-memory transport: the only module that names iceoryx2.
//!
//! A [`Link`] is one iceoryx2 node (`ipc_threadsafe`, so a `Participant` or `Hub` may move to another
//! thread; signal handling disabled, log level Error). It opens (or creates)
//! the run's services with one fixed set of settings, so whichever process comes first creates them
//! and the others open them compatibly, and hands out small port wrappers: [`MsgTx`]/[`MsgRx`] for
//! `[u8]` messages, [`DataTx`]/[`DataRx`] for `[f32]` arrays with a [`DataHeader`], [`Wake`] (a
//! listener) and [`Ring`] (a notifier).

use std::sync::Once;
use std::time::Duration;

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::error::InterfaceError;
use crate::protocol::DataHeader;

type S = ipc_threadsafe::Service;

/// Messages (control, status) a subscriber may hold before it reads them.
const MSG_BUFFER: usize = 64;
/// Initial capacity of a message sample, bytes (grows by powers of two if needed).
const MSG_INITIAL_LEN: usize = 4096;
/// Data samples a subscriber may hold **per publisher** (iceoryx2 keeps one queue per publisher-subscriber
/// pair). A reader's writer is at most 3 samples ahead: the participant in the explicit schemes, the
/// coupler's relay in the implicit ones. In the implicit schemes a participant's subscriber also gets
/// the peer's own samples, which it skips and reads only when the coupler's queue is empty: that queue
/// can overflow, dropping the peer's oldest samples silently, which is harmless (docs/interface.md,
/// "Data arrays and tags").
const DATA_BUFFER: usize = 8;

fn tr(context: &str, e: impl std::fmt::Debug) -> InterfaceError {
    InterfaceError::Transport(format!("{context}: {e:?}"))
}

fn service_name(name: &str) -> Result<ServiceName, InterfaceError> {
    ServiceName::new(name).map_err(|e| tr(&format!("service name {name:?}"), e))
}

/// Sets iceoryx2's log level to Error, once per process.
pub(crate) fn quiet() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| set_log_level(LogLevel::Error));
}

/// One iceoryx2 node of this process.
pub(crate) struct Link {
    node: Node<S>,
}

impl Link {
    /// A node with signal handling disabled (the programs handle SIGINT/SIGTERM themselves).
    pub(crate) fn new() -> Result<Link, InterfaceError> {
        quiet();
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| tr("creating the iceoryx2 node", e))?;
        Ok(Link { node })
    }

    /// Removes the resources of dead nodes (crashed processes) from every service.
    pub(crate) fn cleanup_dead_nodes(&self) {
        // blocking (bounded): the try_ variant skips a dead node whose cleanup lock another process
        // holds at that moment, which left a killed participant's services behind now and then
        let _ = self
            .node
            .blocking_cleanup_dead_nodes(std::time::Duration::from_millis(500));
    }

    fn msg_service(&self, name: &str) -> Result<PubSubFactory<S, [u8], ()>, InterfaceError> {
        self.node
            .service_builder(&service_name(name)?)
            .publish_subscribe::<[u8]>()
            .subscriber_max_buffer_size(MSG_BUFFER)
            .history_size(0)
            .max_publishers(4)
            .max_subscribers(4)
            .max_nodes(8)
            .open_or_create()
            .map_err(|e| tr(&format!("opening service {name}"), e))
    }

    fn data_service(
        &self,
        name: &str,
    ) -> Result<PubSubFactory<S, [f32], DataHeader>, InterfaceError> {
        self.node
            .service_builder(&service_name(name)?)
            .publish_subscribe::<[f32]>()
            .user_header::<DataHeader>()
            .subscriber_max_buffer_size(DATA_BUFFER)
            .history_size(0)
            .max_publishers(2)
            .max_subscribers(2)
            .max_nodes(8)
            .open_or_create()
            .map_err(|e| tr(&format!("opening service {name}"), e))
    }

    fn event_service(&self, name: &str) -> Result<EventFactory<S>, InterfaceError> {
        self.node
            .service_builder(&service_name(name)?)
            .event()
            .max_notifiers(8)
            .max_listeners(2)
            .max_nodes(8)
            .open_or_create()
            .map_err(|e| tr(&format!("opening service {name}"), e))
    }

    /// Keeps a data service alive without ports (the coupler holds all of a run's services).
    pub(crate) fn hold_data(&self, name: &str) -> Result<Held, InterfaceError> {
        Ok(Held {
            _service: self.data_service(name)?,
        })
    }

    /// A publisher of `[u8]` messages on `name`.
    pub(crate) fn msg_tx(&self, name: &str) -> Result<MsgTx, InterfaceError> {
        let service = self.msg_service(name)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(MSG_INITIAL_LEN)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| tr(&format!("publisher on {name}"), e))?;
        Ok(MsgTx {
            publisher,
            _service: service,
        })
    }

    /// A subscriber of `[u8]` messages on `name`.
    pub(crate) fn msg_rx(&self, name: &str) -> Result<MsgRx, InterfaceError> {
        let service = self.msg_service(name)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| tr(&format!("subscriber on {name}"), e))?;
        Ok(MsgRx {
            subscriber,
            _service: service,
        })
    }

    /// A publisher of `[f32]` arrays of `len` elements on `name`.
    pub(crate) fn data_tx(&self, name: &str, len: usize) -> Result<DataTx, InterfaceError> {
        let service = self.data_service(name)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(len.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| tr(&format!("publisher on {name}"), e))?;
        Ok(DataTx {
            publisher,
            _service: service,
        })
    }

    /// A subscriber of `[f32]` arrays on `name`.
    pub(crate) fn data_rx(&self, name: &str) -> Result<DataRx, InterfaceError> {
        let service = self.data_service(name)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| tr(&format!("subscriber on {name}"), e))?;
        Ok(DataRx {
            subscriber,
            _service: service,
        })
    }

    /// A listener on the event service `name` (the waiting party's own).
    pub(crate) fn wake(&self, name: &str) -> Result<Wake, InterfaceError> {
        let service = self.event_service(name)?;
        let listener = service
            .listener_builder()
            .create()
            .map_err(|e| tr(&format!("listener on {name}"), e))?;
        Ok(Wake {
            listener,
            _service: service,
        })
    }

    /// A notifier on the event service `name` (another party's wake service).
    pub(crate) fn ring(&self, name: &str) -> Result<Ring, InterfaceError> {
        let service = self.event_service(name)?;
        let notifier = service
            .notifier_builder()
            .create()
            .map_err(|e| tr(&format!("notifier on {name}"), e))?;
        Ok(Ring {
            notifier,
            _service: service,
        })
    }
}

/// A data service kept open without ports.
pub(crate) struct Held {
    _service: PubSubFactory<S, [f32], DataHeader>,
}

/// Publishes `[u8]` messages.
pub(crate) struct MsgTx {
    publisher: Publisher<S, [u8], ()>,
    _service: PubSubFactory<S, [u8], ()>,
}

impl MsgTx {
    /// Sends one message.
    pub(crate) fn send(&self, bytes: &[u8]) -> Result<(), InterfaceError> {
        let sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(|e| tr("loaning a message sample", e))?;
        sample
            .write_from_slice(bytes)
            .send()
            .map_err(|e| tr("sending a message", e))?;
        Ok(())
    }
}

/// Receives `[u8]` messages.
pub(crate) struct MsgRx {
    subscriber: Subscriber<S, [u8], ()>,
    _service: PubSubFactory<S, [u8], ()>,
}

impl MsgRx {
    /// The next message, if one is there.
    pub(crate) fn try_recv(&self) -> Result<Option<Vec<u8>>, InterfaceError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(sample.payload().to_vec())),
            Ok(None) => Ok(None),
            Err(e) => Err(tr("receiving a message", e)),
        }
    }
}

/// Publishes `[f32]` arrays.
pub(crate) struct DataTx {
    publisher: Publisher<S, [f32], DataHeader>,
    _service: PubSubFactory<S, [f32], DataHeader>,
}

impl DataTx {
    /// Loans a sample, writes `header` and `data` into shared memory, sends it.
    pub(crate) fn send(&self, header: DataHeader, data: &[f32]) -> Result<(), InterfaceError> {
        let mut sample = self
            .publisher
            .loan_slice_uninit(data.len())
            .map_err(|e| tr("loaning a data sample", e))?;
        *sample.user_header_mut() = header;
        sample
            .write_from_slice(data)
            .send()
            .map_err(|e| tr("sending a data sample", e))?;
        Ok(())
    }
}

/// Receives `[f32]` arrays.
pub(crate) struct DataRx {
    subscriber: Subscriber<S, [f32], DataHeader>,
    _service: PubSubFactory<S, [f32], DataHeader>,
}

impl DataRx {
    /// If a sample is there, hands its header and payload (still in shared memory) to `f`.
    pub(crate) fn try_recv<T>(
        &self,
        f: impl FnOnce(&DataHeader, &[f32]) -> T,
    ) -> Result<Option<T>, InterfaceError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(f(sample.user_header(), sample.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(tr("receiving a data sample", e)),
        }
    }
}

/// Sleeps until woken (an event on this party's wake service) or a timeout.
pub(crate) struct Wake {
    listener: Listener<S>,
    _service: EventFactory<S>,
}

impl Wake {
    /// Waits at most `timeout` for a notification (returns early on one; pending ones are consumed).
    /// A signal delivered to this process meanwhile gives [`InterfaceError::Interrupted`].
    pub(crate) fn wait(&self, timeout: Duration) -> Result<(), InterfaceError> {
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(_) => Ok(()),
            Err(ListenerWaitError::InterruptSignal) => Err(InterfaceError::Interrupted),
            Err(e) => Err(tr("waiting on a listener", e)),
        }
    }
}

/// Wakes another party.
pub(crate) struct Ring {
    notifier: Notifier<S>,
    _service: EventFactory<S>,
}

impl Ring {
    /// Notifies the listener(s).
    pub(crate) fn ring(&self) -> Result<(), InterfaceError> {
        self.notifier
            .notify()
            .map_err(|e| tr("notifying", e))
            .map(|_| ())
    }
}

/// Names of every iceoryx2 service (any pattern) whose name contains `needle`, after removing dead
/// nodes' resources.
pub(crate) fn services_containing(needle: &str) -> Result<Vec<String>, InterfaceError> {
    let link = Link::new()?;
    link.cleanup_dead_nodes();
    let mut names = Vec::new();
    S::list(Config::global_config(), |service| {
        let name = service.static_details.name().as_str().to_string();
        if name.contains(needle) {
            names.push(name);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| tr("listing services", e))?;
    drop(link);
    names.sort();
    Ok(names)
}
