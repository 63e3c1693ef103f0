//! The iceoryx2 side of `wbc record`: subscribers with the contract's QoS, the state
//! wake-up, the driver handshake, and a stream that writes what it receives to its CSV.

use super::schema::{Columns, Row};
use super::sequence::SeqReport;
use super::StreamReport;
use anyhow::{bail, Context, Result};
use controller::rt::ipc::Ipc;
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError;
use shm_types::{qos, service, Handshake};
use std::fmt::Debug;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::Duration;

/// One recorded stream: its subscriber, its CSV and its sequence accounting.
pub(super) struct Stream<T: Row> {
    sub: Subscriber<Ipc, T, ()>,
    out: BufWriter<File>,
    path: PathBuf,
    columns: Option<Columns>,
    pub seq: SeqReport,
    truncated: u64,
}

impl<T: Row> Stream<T> {
    pub(super) fn open(node: &Node<Ipc>, name: &str, depth: usize, path: PathBuf) -> Result<Self> {
        let sub = subscribe::<T>(node, name, 0, depth)?;
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(Stream {
            sub,
            out: BufWriter::with_capacity(1 << 20, file),
            path,
            columns: None,
            seq: SeqReport::default(),
            truncated: 0,
        })
    }

    /// Writes a sample unless it repeats the previous cycle; the header comes with the
    /// first row.
    pub(super) fn write(
        &mut self,
        s: &T,
        base: Columns,
        joints: &[String],
        new_session: bool,
    ) -> Result<()> {
        if !self.seq.observe(s.seq(), new_session) {
            return Ok(());
        }
        let c = *self.columns.get_or_insert_with(|| s.columns(base));
        let io = |e| anyhow::Error::new(e).context(format!("writing {}", self.path.display()));
        if self.seq.rows == 1 {
            writeln!(self.out, "{}", T::header(&c, joints).join(",")).map_err(io)?;
        }
        if !s.write(&c, &mut self.out).map_err(io)? {
            self.truncated += 1;
        }
        self.out.write_all(b"\n").map_err(io)
    }

    /// The next queued sample.
    pub(super) fn next(&self) -> Result<Option<T>> {
        match self.sub.receive() {
            Ok(s) => Ok(s.map(|s| *s.payload())),
            Err(e) => bail!("receiving from {}: {e:?}", self.path.display()),
        }
    }

    /// Writes every queued sample answering a state up to `up_to` (later ones are dropped:
    /// the state stream already ended).
    pub(super) fn drain(
        &mut self,
        base: Columns,
        joints: &[String],
        up_to: Option<u64>,
    ) -> Result<()> {
        while let Some(s) = self.next()? {
            if up_to.is_none_or(|last| s.seq() <= last) {
                self.write(&s, base, joints, false)?;
            }
        }
        Ok(())
    }

    /// Flushes the CSV; the stream's part of recording.json and its truncated rows.
    pub(super) fn finish(mut self) -> Result<(StreamReport, u64)> {
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))?;
        let file = self
            .path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok((
            StreamReport {
                file,
                queue_depth: self.depth(),
                seq: self.seq,
            },
            self.truncated,
        ))
    }

    /// Samples the subscriber queues before it overflows.
    pub(super) fn depth(&self) -> usize {
        self.sub.buffer_size()
    }
}

fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|e| anyhow::anyhow!("bad service name '{name}': {e:?}"))
}

/// A subscriber with the contract's QoS. Creates the service with `depth` when it does not
/// exist yet (the contract's QoS are minimum requirements, so the loop opens it as it is);
/// otherwise opens it and takes the depth it has.
pub(super) fn subscribe<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &str,
    history: usize,
    depth: usize,
) -> Result<Subscriber<Ipc, T, ()>> {
    let sn = service_name(name)?;
    let builder = |buffer: usize| {
        node.service_builder(&sn)
            .publish_subscribe::<T>()
            .max_publishers(qos::MAX_PUBLISHERS)
            .max_subscribers(qos::MAX_SUBSCRIBERS)
            .max_nodes(qos::MAX_NODES)
            .subscriber_max_buffer_size(buffer)
            .history_size(history)
            .enable_safe_overflow(true)
    };
    let factory = match builder(depth.max(qos::BUFFER)).create() {
        Ok(f) => f,
        Err(
            PublishSubscribeCreateError::AlreadyExists
            | PublishSubscribeCreateError::IsBeingCreatedByAnotherInstance,
        ) => builder(qos::BUFFER)
            .open_or_create()
            .map_err(|e| anyhow::anyhow!("cannot open service '{name}': {e:?}"))?,
        Err(e) => bail!("cannot create service '{name}': {e:?}"),
    };
    let max = factory.static_config().subscriber_max_buffer_size();
    factory
        .subscriber_builder()
        .buffer_size(depth.clamp(1, max))
        .create()
        .map_err(|e| anyhow::anyhow!("cannot subscribe to '{name}': {e:?}"))
}

/// A listener on the driver's state wake-up event (same QoS as the loop's).
pub(super) fn state_wake_listener(node: &Node<Ipc>) -> Result<Listener<Ipc>> {
    node.service_builder(&service_name(service::STATE_WAKE)?)
        .event()
        .max_notifiers(qos::MAX_EVENT_PORTS)
        .max_listeners(qos::MAX_EVENT_PORTS)
        .max_nodes(qos::MAX_NODES)
        .deadline(Duration::from_millis(qos::WAKE_DEADLINE_MS))
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("cannot open event '{}': {e:?}", service::STATE_WAKE))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("cannot listen on '{}': {e:?}", service::STATE_WAKE))
}

/// Longest wait of one turn of the loop (the stop flag and timeouts are checked between).
const WAIT: Duration = Duration::from_millis(10);

/// Waits for the next state wake-up (or `WAIT`) and drains the pending ones.
pub(super) fn wait(waitset: &WaitSet<Ipc>, listener: &Listener<Ipc>) -> Result<()> {
    waitset
        .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, WAIT)
        .map_err(|e| anyhow::anyhow!("waiting for states: {e:?}"))?;
    listener
        .try_wait(|_| {})
        .map(|_| ())
        .map_err(|e| anyhow::anyhow!("draining state wake-ups: {e:?}"))
}

/// The newest driver handshake queued, if any.
pub(super) fn latest_handshake(sub: &Subscriber<Ipc, Handshake, ()>) -> Result<Option<Handshake>> {
    let mut latest = None;
    loop {
        match sub.receive() {
            Ok(Some(s)) => latest = Some(*s.payload()),
            Ok(None) => return Ok(latest),
            Err(e) => bail!("receiving the driver handshake: {e:?}"),
        }
    }
}
