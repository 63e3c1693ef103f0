//! iceoryx2 plumbing of either side of the loop: a [`Domain`] (the `global.prefix` that
//! isolates one robot instance), a [`Link`] (the ports one side owns: [`DriverLink`],
//! [`ControllerLink`]), and dead-node cleanup, run at start and by a [`DeadNodeMonitor`]
//! thread off the RT path.

use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::{Notifier, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_types::{qos, service, Command, Handshake, State};
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// The iceoryx2 service variant used between processes.
pub type Ipc = ipc::Service;

/// What went wrong talking to iceoryx2.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    #[error("domain name '{0}' is not usable: 1 to 32 characters among A-Z a-z 0-9 _ -")]
    BadDomain(String),
    #[error("cannot {what}: {detail}{hint}")]
    Setup {
        what: String,
        detail: String,
        hint: &'static str,
    },
    #[error("{what} failed: {detail}")]
    Transfer { what: &'static str, detail: String },
}

/// Added to set-up errors that may come from another user's files.
const PERMISSION_HINT: &str = " (iceoryx2 keeps its files under /tmp/iceoryx2 and /dev/shm \
    readable only by the user who created them: run driver and controller as the same user, \
    or use another --domain)";

fn setup_error(what: impl Into<String>, e: impl Debug) -> IpcError {
    let detail = format!("{e:?}");
    let hint = if detail.contains("Permission") || detail.contains("Internal") {
        PERMISSION_HINT
    } else {
        ""
    };
    IpcError::Setup {
        what: what.into(),
        detail,
        hint,
    }
}

/// Sets iceoryx2's log level to `IOX2_LOG_LEVEL`, or Error when unset (otherwise every
/// process warns that no config file was loaded).
pub fn init_logging() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// One isolated robot instance: an iceoryx2 config whose `global.prefix` is
/// [`shm_types::domain_prefix`] of the domain name.
#[derive(Debug, Clone)]
pub struct Domain {
    name: String,
    config: Config,
}

impl Domain {
    pub fn new(name: &str) -> Result<Domain, IpcError> {
        let ok = !name.is_empty()
            && name.len() <= 32
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if !ok {
            return Err(IpcError::BadDomain(name.to_string()));
        }
        let mut config = Config::default();
        config.global.prefix = FileName::new(shm_types::domain_prefix(name).as_bytes())
            .map_err(|_| IpcError::BadDomain(name.to_string()))?;
        Ok(Domain {
            name: name.to_string(),
            config,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// A node of this domain; iceoryx2's own signal handling is off (the process owns
    /// SIGINT and SIGTERM).
    pub fn node(&self, name: &str) -> Result<Node<Ipc>, IpcError> {
        let node_name = NodeName::new(name).map_err(|e| setup_error("name a node", e))?;
        NodeBuilder::new()
            .name(&node_name)
            .config(&self.config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| setup_error(format!("create node '{name}' in domain '{}'", self.name), e))
    }

    /// Removes every trace of the domain once its processes are gone: dead nodes'
    /// resources, then each file carrying its prefix (iceoryx2 keeps a management segment
    /// per prefix even after a clean exit). For private, run-scoped domains.
    pub fn remove_files(&self) {
        self.clean_dead_nodes();
        let prefix = shm_types::domain_prefix(&self.name);
        let root = self.config.global.root_path().as_bytes();
        let root = std::path::PathBuf::from(String::from_utf8_lossy(root).into_owned());
        let shm = std::path::Path::new("/dev/shm");
        let mut dirs = vec![shm.to_path_buf(), root];
        while let Some(dir) = dirs.pop() {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for entry in entries.flatten() {
                let path = entry.path();
                if path.is_dir() {
                    if dir != shm {
                        dirs.push(path);
                    }
                } else if entry.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(&path);
                }
            }
        }
    }

    /// Removes the resources of every dead node of the domain (crashed runs, killed peers);
    /// returns "name (pid N)" of each one cleaned. Not for the RT path: it walks the file
    /// system.
    pub fn clean_dead_nodes(&self) -> Vec<String> {
        let mut cleaned = Vec::new();
        let _ = Node::<Ipc>::list(&self.config, |state| {
            if let NodeState::Dead(view) = state {
                let who = match view.details() {
                    Some(d) => format!("'{}' (pid {})", d.name().as_str(), d.process_id().value()),
                    None => "a node without details".to_string(),
                };
                if view.try_remove_stale_resources().is_ok() {
                    cleaned.push(who);
                }
            }
            CallbackProgression::Continue
        });
        cleaned
    }
}

/// Watches the domain from a background thread: every `interval` it removes dead nodes'
/// resources (so a restarted peer can take their place) and counts them; the RT loop only
/// reads the counter.
#[derive(Debug)]
pub struct DeadNodeMonitor {
    stop: Arc<AtomicBool>,
    cleaned: Arc<AtomicU64>,
    thread: Option<JoinHandle<()>>,
}

impl DeadNodeMonitor {
    /// Starts the thread; it prints one line per dead node, prefixed with `who`.
    pub fn start(domain: &Domain, who: &'static str, interval: Duration) -> DeadNodeMonitor {
        let stop = Arc::new(AtomicBool::new(false));
        let cleaned = Arc::new(AtomicU64::new(0));
        let (s, c, d) = (stop.clone(), cleaned.clone(), domain.clone());
        let thread = std::thread::Builder::new()
            .name("dead-node-monitor".into())
            .spawn(move || {
                while !s.load(Ordering::Relaxed) {
                    for node in d.clean_dead_nodes() {
                        eprintln!("{who}: peer node {node} died; cleaned up its resources");
                        c.fetch_add(1, Ordering::SeqCst);
                    }
                    std::thread::sleep(interval);
                }
            })
            .ok();
        DeadNodeMonitor {
            stop,
            cleaned,
            thread,
        }
    }

    /// Dead nodes cleaned since the start.
    #[inline]
    pub fn cleaned(&self) -> u64 {
        self.cleaned.load(Ordering::Relaxed)
    }
}

impl Drop for DeadNodeMonitor {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Names of the services one side publishes and subscribes.
struct Routes {
    tx: &'static str,
    tx_wake: &'static str,
    rx: &'static str,
    rx_wake: &'static str,
    hs_tx: &'static str,
    hs_rx: &'static str,
}

/// The ports one side of the loop owns: it publishes `Tx` (and notifies), receives `Rx`
/// (and waits on its wake-up event), and exchanges handshakes. Not `Send`: create it in
/// the RT thread.
pub struct Link<
    Tx: Debug + ZeroCopySend + Copy + 'static,
    Rx: Debug + ZeroCopySend + Copy + 'static,
> {
    tx: Publisher<Ipc, Tx, ()>,
    rx: Subscriber<Ipc, Rx, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    hs_tx: Publisher<Ipc, Handshake, ()>,
    hs_rx: Subscriber<Ipc, Handshake, ()>,
    /// The service `rx` receives from, for how many peers publish on it.
    rx_service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, Rx, ()>,
    missed_wake_deadlines: std::cell::Cell<u64>,
    // Dropped last: the ports above belong to it.
    node: Node<Ipc>,
}

/// The driver's side: publishes [`State`], receives [`Command`].
pub type DriverLink = Link<State, Command>;
/// The controller's side: publishes [`Command`], receives [`State`].
pub type ControllerLink = Link<Command, State>;

impl DriverLink {
    pub fn driver(domain: &Domain, node_name: &str) -> Result<DriverLink, IpcError> {
        Link::open(
            domain,
            node_name,
            Routes {
                tx: service::STATE,
                tx_wake: service::STATE_WAKE,
                rx: service::COMMAND,
                rx_wake: service::COMMAND_WAKE,
                hs_tx: service::DRIVER_HANDSHAKE,
                hs_rx: service::CONTROLLER_HANDSHAKE,
            },
        )
    }
}

impl ControllerLink {
    pub fn controller(domain: &Domain, node_name: &str) -> Result<ControllerLink, IpcError> {
        Link::open(
            domain,
            node_name,
            Routes {
                tx: service::COMMAND,
                tx_wake: service::COMMAND_WAKE,
                rx: service::STATE,
                rx_wake: service::STATE_WAKE,
                hs_tx: service::CONTROLLER_HANDSHAKE,
                hs_rx: service::DRIVER_HANDSHAKE,
            },
        )
    }
}

fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| setup_error(format!("name service '{name}'"), e))
}

/// A publisher of `T` on `service_name` with the contract's QoS, for the side channels
/// (diagnostics, behavior commands).
pub fn publisher<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &str,
) -> Result<Publisher<Ipc, T, ()>, IpcError> {
    open_pubsub::<T>(node, name, 0)?
        .publisher_builder()
        .create()
        .map_err(|e| setup_error(format!("publish on '{name}'"), e))
}

/// A subscriber of `T` on `service_name` with the contract's QoS, for the side channels.
pub fn subscriber<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &str,
) -> Result<Subscriber<Ipc, T, ()>, IpcError> {
    open_pubsub::<T>(node, name, 0)?
        .subscriber_builder()
        .buffer_size(qos::BUFFER)
        .create()
        .map_err(|e| setup_error(format!("subscribe to '{name}'"), e))
}

/// Opens (or creates) a publish-subscribe service with the contract's QoS.
fn open_pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &str,
    history: usize,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>, IpcError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .subscriber_max_buffer_size(qos::BUFFER)
        .history_size(history)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| setup_error(format!("open service '{name}'"), e))
}

/// Opens (or creates) a wake-up event service with the contract's deadline.
fn open_event(
    node: &Node<Ipc>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, IpcError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(qos::MAX_EVENT_PORTS)
        .max_listeners(qos::MAX_EVENT_PORTS)
        .max_nodes(qos::MAX_NODES)
        .deadline(Duration::from_millis(qos::WAKE_DEADLINE_MS))
        .open_or_create()
        .map_err(|e| setup_error(format!("open event service '{name}'"), e))
}

impl<Tx: Debug + ZeroCopySend + Copy + 'static, Rx: Debug + ZeroCopySend + Copy + 'static>
    Link<Tx, Rx>
{
    fn open(domain: &Domain, node_name: &str, r: Routes) -> Result<Self, IpcError> {
        let node = domain.node(node_name)?;
        let tx = open_pubsub::<Tx>(&node, r.tx, 0)?
            .publisher_builder()
            .create()
            .map_err(|e| setup_error(format!("publish on '{}'", r.tx), e))?;
        let rx_service = open_pubsub::<Rx>(&node, r.rx, 0)?;
        let rx = rx_service
            .subscriber_builder()
            .buffer_size(qos::BUFFER)
            .create()
            .map_err(|e| setup_error(format!("subscribe to '{}'", r.rx), e))?;
        let notifier = open_event(&node, r.tx_wake)?
            .notifier_builder()
            .create()
            .map_err(|e| setup_error(format!("notify on '{}'", r.tx_wake), e))?;
        let listener = open_event(&node, r.rx_wake)?
            .listener_builder()
            .create()
            .map_err(|e| setup_error(format!("listen on '{}'", r.rx_wake), e))?;
        let hs_tx = open_pubsub::<Handshake>(&node, r.hs_tx, qos::HANDSHAKE_HISTORY)?
            .publisher_builder()
            .create()
            .map_err(|e| setup_error(format!("publish on '{}'", r.hs_tx), e))?;
        let hs_rx = open_pubsub::<Handshake>(&node, r.hs_rx, qos::HANDSHAKE_HISTORY)?
            .subscriber_builder()
            .buffer_size(qos::BUFFER)
            .create()
            .map_err(|e| setup_error(format!("subscribe to '{}'", r.hs_rx), e))?;
        Ok(Link {
            tx,
            rx,
            notifier,
            listener,
            hs_tx,
            hs_rx,
            rx_service,
            missed_wake_deadlines: std::cell::Cell::new(0),
            node,
        })
    }

    /// Publishers connected now to the service this side receives (the controller's side:
    /// the drivers publishing states). Read from the service's shared state; no allocation.
    pub fn peer_publishers(&self) -> usize {
        self.rx_service.dynamic_config().number_of_publishers()
    }

    /// Publishes `msg` (copied into a loaned sample) and wakes the peer.
    #[inline]
    pub fn send(&self, msg: &Tx) -> Result<(), IpcError> {
        let sample = self.tx.loan_uninit().map_err(|e| IpcError::Transfer {
            what: "loan",
            detail: format!("{e:?}"),
        })?;
        sample
            .write_payload(*msg)
            .send()
            .map_err(|e| IpcError::Transfer {
                what: "send",
                detail: format!("{e:?}"),
            })?;
        match self.notifier.notify() {
            Ok(_) => Ok(()),
            // Delivered, but later than the service deadline after the previous one.
            Err(NotifierNotifyError::MissedDeadline) => {
                self.missed_wake_deadlines
                    .set(self.missed_wake_deadlines.get() + 1);
                Ok(())
            }
            Err(e) => Err(IpcError::Transfer {
                what: "notify",
                detail: format!("{e:?}"),
            }),
        }
    }

    /// Drains the subscriber into `out`, keeping the newest sample; returns how many
    /// samples were taken (0: nothing new, `out` untouched).
    #[inline]
    pub fn receive_latest(&self, out: &mut Rx) -> Result<usize, IpcError> {
        let mut n = 0;
        loop {
            match self.rx.receive() {
                Ok(Some(sample)) => {
                    *out = *sample.payload();
                    n += 1;
                }
                Ok(None) => return Ok(n),
                Err(e) => {
                    return Err(IpcError::Transfer {
                        what: "receive",
                        detail: format!("{e:?}"),
                    })
                }
            }
        }
    }

    /// Blocks until the peer's wake-up event fires or `timeout` passes, then drains the
    /// pending wake-ups. ppoll on the listener's socket: nanosecond timeout on an hrtimer
    /// (the socket's own receive timeout counts in scheduler ticks, and 0 would mean never).
    #[inline]
    pub fn wait_wakeup(&self, timeout: Duration) -> Result<(), IpcError> {
        // SAFETY: the descriptor stays valid for the listener's lifetime; we only poll it.
        let fd = unsafe { self.listener.file_descriptor().native_handle() };
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
        let rc = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(IpcError::Transfer {
                    what: "wait",
                    detail: e.to_string(),
                });
            }
        }
        self.drain_wakeups()
    }

    /// Tries `take` until it returns true (then true), `deadline_ns` passes or `stop`
    /// says so (then false); between tries it busy-polls (`spin`) or blocks on the peer's
    /// wake-up event until the deadline.
    #[inline]
    pub fn wait_for<E: From<IpcError>>(
        &self,
        deadline_ns: u64,
        spin: bool,
        stop: impl Fn() -> bool,
        mut take: impl FnMut(&Self) -> Result<bool, E>,
    ) -> Result<bool, E> {
        loop {
            if take(self)? {
                return Ok(true);
            }
            let now = crate::clock::now_ns();
            if now >= deadline_ns || stop() {
                return Ok(false);
            }
            if spin {
                std::hint::spin_loop();
            } else {
                self.wait_wakeup(Duration::from_nanos(deadline_ns - now))?;
            }
        }
    }

    /// Drains pending wake-ups without blocking (a WaitSet user must, or it wakes again).
    #[inline]
    pub fn drain_wakeups(&self) -> Result<(), IpcError> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| IpcError::Transfer {
                what: "drain wake-ups",
                detail: format!("{e:?}"),
            })
    }

    /// The wake-up listener, to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// The wake-up event's deadline (iceoryx2 service property).
    pub fn wake_deadline(&self) -> Duration {
        self.listener
            .deadline()
            .unwrap_or(Duration::from_millis(qos::WAKE_DEADLINE_MS))
    }

    /// Our notifications that came later than the service deadline after the previous one.
    pub fn missed_wake_deadlines(&self) -> u64 {
        self.missed_wake_deadlines.get()
    }

    /// Publishes our handshake (history 1: a peer that subscribes later still gets it).
    pub fn publish_handshake(&self, h: &Handshake) -> Result<(), IpcError> {
        self.hs_tx
            .send_copy(*h)
            .map(|_| ())
            .map_err(|e| IpcError::Transfer {
                what: "send handshake",
                detail: format!("{e:?}"),
            })
    }

    /// The next peer handshake received, if any.
    pub fn receive_handshake(&self, out: &mut Handshake) -> Result<bool, IpcError> {
        match self.hs_rx.receive() {
            Ok(Some(sample)) => {
                *out = *sample.payload();
                Ok(true)
            }
            Ok(None) => Ok(false),
            Err(e) => Err(IpcError::Transfer {
                what: "receive handshake",
                detail: format!("{e:?}"),
            }),
        }
    }

    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }
}

/// A session id for a handshake: different at every start (time, pid), never 0.
pub fn new_session() -> u64 {
    use std::hash::BuildHasher;
    let seed = (crate::clock::now_ns(), std::process::id());
    std::collections::hash_map::RandomState::new().hash_one(seed) | 1
}
