//! `wbc record`: subscribes to the state, command and diagnostics of a running loop and
//! writes one CSV per stream (one row per cycle, named columns with units) plus
//! `recording.json` (robot, joint names, rows, sequence gaps and duplicates per stream).
//!
//! No sample is lost as long as the recorder keeps within its queue depth of the loop: it
//! wakes on every state, drains each subscriber until empty and writes through a buffer.
//! iceoryx2 fixes the depth when a service is created, so a recorder started before the
//! loop creates the services with `--buffer` samples; attached to a running loop it gets
//! the depth the loop made them with, and any loss shows up as gaps in `seq`.

use anyhow::{bail, Context, Result};
use clap::Args;
use controller::rt::clock::now_ns;
use controller::rt::ipc::{self, Domain, Ipc};
use controller::rt::signal::{install_termination_handler, stop_requested};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError;
use serde::{Deserialize, Serialize};
use shm_types::{
    decode_name, handshake_flags, qos, service, status, Command, Diagnostics, Handshake, State,
    MAX_FEET, MAX_LEVELS, MAX_TASKS,
};
use std::fmt::Debug;
use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Args)]
pub struct RecordArgs {
    /// Directory for state.csv, command.csv, diagnostics.csv and recording.json (created
    /// if missing; files of an earlier recording there are replaced).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// iceoryx2 domain of the loop (the --domain given to wbc-plant and wbc-controller).
    #[arg(long, default_value = "default", value_name = "NAME")]
    domain: String,
    /// Stop after this many seconds (wall clock, counted from the first state). Recording
    /// also ends at --cycles, on Ctrl-C (SIGINT/SIGTERM), when the driver shuts down, or
    /// --timeout after the last state.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Stop after this many cycles (states) are recorded.
    #[arg(long, value_name = "N")]
    cycles: Option<u64>,
    /// Give up when no driver handshake arrives within this many seconds; once recording,
    /// this long without a new state ends the recording (the driver stopped or died).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    timeout: f64,
    /// Queue depth per stream: how many samples the recorder may fall behind the loop
    /// without losing any. Effective only when the recorder starts before the loop and so
    /// creates the services (the driver's state publisher then maps about 8 × N × 1.8 kB
    /// of shared memory, which a driver under mlockall must be allowed to lock); a running
    /// loop keeps the depth it created them with (4), and recording.json says which depth
    /// each stream got.
    #[arg(long, default_value_t = 2048, value_name = "N",
          value_parser = controller::rt::input::usize_in(1, 1 << 16))]
    buffer: usize,
}

/// Names of the files of a recording.
pub const STATE_CSV: &str = "state.csv";
pub const COMMAND_CSV: &str = "command.csv";
pub const DIAGNOSTICS_CSV: &str = "diagnostics.csv";
pub const RECORDING_JSON: &str = "recording.json";

/// Column names shared by the recorder and `wbc plot`.
pub mod col {
    pub const SEQ: &str = "seq";
    pub const TIME: &str = "t_s";
    pub const STAMP: &str = "stamp_ns";
    pub const STATE_STAMP: &str = "state_stamp_ns";
    pub const STATE_RECEIVED: &str = "state_received_ns";
    pub const COMPUTE: &str = "compute_ns";
    pub const STATE_AGE: &str = "state_age_ns";
    pub const N_TASKS: &str = "n_tasks";
    pub const N_LEVELS: &str = "n_levels";
    /// Floating-base pose: position (m) then quaternion x, y, z, w.
    pub const BASE_POSE: [&str; 7] = [
        "base_x_m", "base_y_m", "base_z_m", "base_qx", "base_qy", "base_qz", "base_qw",
    ];
    /// Floating-base twist in the base frame: linear (m/s) then angular (rad/s).
    pub const BASE_TWIST: [&str; 6] = [
        "base_vx_m_s",
        "base_vy_m_s",
        "base_vz_m_s",
        "base_wx_rad_s",
        "base_wy_rad_s",
        "base_wz_rad_s",
    ];
    pub const FEET: [&str; super::MAX_FEET] = ["left_foot", "right_foot"];
    const WRENCH: [&str; 6] = ["fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm"];

    pub fn q(joint: &str) -> String {
        format!("q_{joint}_rad")
    }
    pub fn v(joint: &str) -> String {
        format!("v_{joint}_rad_s")
    }
    pub fn tau_applied(joint: &str) -> String {
        format!("tau_applied_{joint}_Nm")
    }
    pub fn tau(joint: &str) -> String {
        format!("tau_{joint}_Nm")
    }
    pub fn task_error(i: usize) -> String {
        format!("task{i}_error")
    }
    pub fn level_rank(i: usize) -> String {
        format!("level{i}_rank")
    }
    pub fn wrench(foot: &str) -> impl Iterator<Item = String> + '_ {
        WRENCH.iter().map(move |w| format!("{foot}_{w}"))
    }
}

/// What the driver's handshake says about the recording.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Robot {
    pub robot: String,
    pub joint_names: Vec<String>,
    pub floating_base: bool,
    pub lockstep: bool,
    pub period_ns: u64,
}

/// Sequence accounting of one stream: every sample should carry the previous `seq` + 1.
/// A driver publishes every cycle, so a state gap is a loss in the recorder's queue. A
/// command (or diagnostics) gap is a cycle with no command seen: lost as well, or, in
/// realtime, never sent (a controller that fell behind answers only the newest state).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SeqReport {
    /// Rows written (one per distinct cycle).
    pub rows: u64,
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
    /// Number of gaps, and samples missing in them.
    pub gaps: u64,
    pub missing: u64,
    /// The missing seq ranges, inclusive (the first [`MAX_LISTED_GAPS`]).
    pub gap_ranges: Vec<[u64; 2]>,
    /// Samples repeating the previous seq (a lockstep driver re-sends its state while no
    /// controller answers, and the controller answers it again); not written.
    pub duplicates: u64,
    /// Times seq went backwards or the driver's session changed (a restarted driver).
    pub restarts: u64,
}

/// Gap ranges kept in [`SeqReport::gap_ranges`]; later gaps are only counted.
pub const MAX_LISTED_GAPS: usize = 100;

impl SeqReport {
    /// Accounts one sample; true when it is a new cycle to write (not a duplicate).
    /// `new_session`: the driver's session changed since the previous sample.
    pub fn observe(&mut self, seq: u64, new_session: bool) -> bool {
        match self.last_seq {
            None => self.first_seq = Some(seq),
            Some(last) if new_session || seq < last => self.restarts += 1,
            Some(last) if seq == last => {
                self.duplicates += 1;
                return false;
            }
            Some(last) if seq > last + 1 => {
                self.gaps += 1;
                self.missing += seq - last - 1;
                if self.gap_ranges.len() < MAX_LISTED_GAPS {
                    self.gap_ranges.push([last + 1, seq - 1]);
                }
            }
            Some(_) => {}
        }
        self.last_seq = Some(seq);
        self.rows += 1;
        true
    }
}

/// Per-stream part of `recording.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StreamReport {
    pub file: String,
    /// Subscriber queue depth the recorder got for this stream.
    pub queue_depth: usize,
    #[serde(flatten)]
    pub seq: SeqReport,
}

/// `recording.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Recording {
    pub domain: String,
    #[serde(flatten)]
    pub robot: Robot,
    /// Driver sessions seen (hex), in order.
    pub driver_sessions: Vec<String>,
    /// Why the recording ended.
    pub stopped_by: String,
    /// Wall-clock seconds from the first to the last state recorded.
    pub duration_s: f64,
    /// Plant time (s) of the first and last state recorded.
    pub plant_time_s: [f64; 2],
    pub state: StreamReport,
    pub command: StreamReport,
    pub diagnostics: StreamReport,
    /// Diagnostics rows whose task or level count exceeded the columns fixed by the first
    /// row (the behavior grew); their extra entries are not in the CSV.
    pub diagnostics_truncated: u64,
    /// Units of the columns whose names cannot carry them, and what a gap means.
    pub notes: String,
}

const NOTES: &str = "q/v/tau columns of a prismatic joint are in m, m/s and N despite the \
    _rad/_rad_s/_Nm names; task errors are m, rad or mixed per primitive; *_ns are \
    CLOCK_MONOTONIC nanoseconds; status, mode and flags are the bit fields of shm-types. \
    A state gap is a loss in the recorder's queue; a command or diagnostics gap is a cycle \
    with no command seen: lost too, or (realtime only) never answered by the controller";

/// Which columns a stream writes: fixed by the handshake and, for diagnostics, the first row.
#[derive(Debug, Clone, Copy)]
struct Columns {
    dof: usize,
    floating: bool,
    tasks: usize,
    levels: usize,
}

/// A message type written as one CSV row per sample.
trait Row: Debug + Copy + ZeroCopySend + 'static {
    fn seq(&self) -> u64;
    /// The columns, given the handshake's and the first row.
    fn columns(&self, base: Columns) -> Columns {
        base
    }
    fn header(c: &Columns, joints: &[String]) -> Vec<String>;
    /// Writes the row (no newline); false when it did not fit the columns.
    fn write(&self, c: &Columns, w: &mut impl Write) -> std::io::Result<bool>;
}

/// Writes `,x` for each value (shortest round-trip form).
fn floats(w: &mut impl Write, xs: &[f64]) -> std::io::Result<()> {
    xs.iter().try_for_each(|x| write!(w, ",{x:?}"))
}

impl Row for State {
    fn seq(&self) -> u64 {
        self.seq
    }

    fn header(c: &Columns, joints: &[String]) -> Vec<String> {
        let mut h: Vec<String> = [
            col::SEQ,
            col::TIME,
            col::STAMP,
            "status",
            "hard_limit_contacts",
            "hard_limit_events",
            "missed_commands",
        ]
        .map(String::from)
        .into();
        if c.floating {
            h.extend(
                col::BASE_POSE
                    .iter()
                    .chain(&col::BASE_TWIST)
                    .map(|s| s.to_string()),
            );
        }
        h.extend(joints.iter().map(|j| col::q(j)));
        h.extend(joints.iter().map(|j| col::v(j)));
        h.extend(joints.iter().map(|j| col::tau_applied(j)));
        for foot in col::FEET {
            h.extend(col::wrench(foot));
            h.push(format!("{foot}_flags"));
        }
        h
    }

    fn write(&self, c: &Columns, w: &mut impl Write) -> std::io::Result<bool> {
        write!(w, "{},{:?},{}", self.seq, self.time, self.stamp_ns)?;
        write!(
            w,
            ",{},{},{},{}",
            self.status, self.hard_limit_contacts, self.hard_limit_events, self.missed_commands
        )?;
        if c.floating {
            floats(w, &self.base_pose)?;
            floats(w, &self.base_twist)?;
        }
        for x in [&self.q, &self.v, &self.tau_applied] {
            floats(w, &x[..c.dof])?;
        }
        for f in &self.feet {
            floats(w, &f.wrench)?;
            write!(w, ",{}", f.flags)?;
        }
        Ok(true)
    }
}

impl Row for Command {
    fn seq(&self) -> u64 {
        self.seq
    }

    fn header(_: &Columns, joints: &[String]) -> Vec<String> {
        let mut h: Vec<String> = [
            col::SEQ,
            col::STAMP,
            col::STATE_STAMP,
            col::STATE_RECEIVED,
            "mode",
        ]
        .map(String::from)
        .into();
        h.extend(joints.iter().map(|j| col::tau(j)));
        h
    }

    fn write(&self, c: &Columns, w: &mut impl Write) -> std::io::Result<bool> {
        write!(
            w,
            "{},{},{},{},{}",
            self.seq, self.stamp_ns, self.state_stamp_ns, self.state_received_ns, self.mode
        )?;
        floats(w, &self.tau[..c.dof])?;
        Ok(true)
    }
}

impl Row for Diagnostics {
    fn seq(&self) -> u64 {
        self.seq
    }

    fn columns(&self, base: Columns) -> Columns {
        Columns {
            tasks: (self.n_tasks as usize).min(MAX_TASKS),
            levels: (self.n_levels as usize).min(MAX_LEVELS),
            ..base
        }
    }

    fn header(c: &Columns, _: &[String]) -> Vec<String> {
        let mut h: Vec<String> = [
            col::SEQ,
            col::STAMP,
            col::COMPUTE,
            col::STATE_AGE,
            "mode",
            col::N_TASKS,
            col::N_LEVELS,
        ]
        .map(String::from)
        .into();
        h.extend((0..c.tasks).map(col::task_error));
        for l in 0..c.levels {
            h.push(col::level_rank(l));
            h.push(format!("level{l}_dim"));
            h.push(format!("level{l}_condition"));
            h.push(format!("level{l}_min_eigenvalue"));
            h.push(format!("level{l}_scale"));
        }
        h.push("contact".into());
        for foot in col::FEET {
            for q in [
                "planned_normal_n",
                "planned_cop_margin_m",
                "planned_friction_ratio",
            ] {
                h.push(format!("{foot}_{q}"));
            }
        }
        h
    }

    fn write(&self, c: &Columns, w: &mut impl Write) -> std::io::Result<bool> {
        write!(
            w,
            "{},{},{},{},{},{},{}",
            self.seq,
            self.stamp_ns,
            self.compute_ns,
            self.state_age_ns,
            self.mode,
            self.n_tasks,
            self.n_levels
        )?;
        let (tasks, levels) = (self.n_tasks as usize, self.n_levels as usize);
        for i in 0..c.tasks {
            if i < tasks {
                write!(w, ",{:?}", self.task_error[i])?;
            } else {
                w.write_all(b",")?;
            }
        }
        for l in 0..c.levels {
            if l < levels {
                write!(
                    w,
                    ",{},{},{:?},{:?},{:?}",
                    self.level_rank[l],
                    self.level_dim[l],
                    self.level_condition[l],
                    self.level_min_eigenvalue[l],
                    self.level_scale[l]
                )?;
            } else {
                w.write_all(b",,,,,")?;
            }
        }
        write!(w, ",{}", self.contact)?;
        for i in 0..MAX_FEET {
            if i < self.n_supports as usize {
                write!(
                    w,
                    ",{:?},{:?},{:?}",
                    self.support_normal[i],
                    self.support_cop_margin[i],
                    self.support_friction_ratio[i]
                )?;
            } else {
                w.write_all(b",,,")?;
            }
        }
        Ok(tasks <= c.tasks && levels <= c.levels)
    }
}

/// One recorded stream: its subscriber, its CSV and its sequence accounting.
struct Stream<T: Row> {
    sub: Subscriber<Ipc, T, ()>,
    out: BufWriter<File>,
    path: PathBuf,
    columns: Option<Columns>,
    seq: SeqReport,
    truncated: u64,
}

impl<T: Row> Stream<T> {
    fn open(node: &Node<Ipc>, name: &str, depth: usize, path: PathBuf) -> Result<Self> {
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
    fn write(&mut self, s: &T, base: Columns, joints: &[String], new_session: bool) -> Result<()> {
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
    fn next(&self) -> Result<Option<T>> {
        match self.sub.receive() {
            Ok(s) => Ok(s.map(|s| *s.payload())),
            Err(e) => bail!("receiving from {}: {e:?}", self.path.display()),
        }
    }

    /// Writes every queued sample answering a state up to `up_to` (later ones are dropped:
    /// the state stream already ended).
    fn drain(&mut self, base: Columns, joints: &[String], up_to: Option<u64>) -> Result<()> {
        while let Some(s) = self.next()? {
            if up_to.is_none_or(|last| s.seq() <= last) {
                self.write(&s, base, joints, false)?;
            }
        }
        Ok(())
    }

    /// Flushes the CSV; the stream's part of recording.json and its truncated rows.
    fn finish(mut self) -> Result<(StreamReport, u64)> {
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
    fn depth(&self) -> usize {
        self.sub.buffer_size()
    }
}

fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|e| anyhow::anyhow!("bad service name '{name}': {e:?}"))
}

/// A subscriber with the contract's QoS. Creates the service with `depth` when it does not
/// exist yet (the contract's QoS are minimum requirements, so the loop opens it as it is);
/// otherwise opens it and takes the depth it has.
fn subscribe<T: Debug + ZeroCopySend + 'static>(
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
fn state_wake_listener(node: &Node<Ipc>) -> Result<Listener<Ipc>> {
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

impl Robot {
    fn from_handshake(h: &Handshake) -> Result<Robot> {
        let dof = (h.dof as usize).min(h.joint_names.len());
        let joint_names = h.joint_names[..dof]
            .iter()
            .map(|n| decode_name(n).map(str::to_string))
            .collect::<Result<Vec<_>, _>>()
            .context("the driver's handshake carries a bad joint name")?;
        Ok(Robot {
            robot: decode_name(&h.robot_name)
                .context("the driver's handshake carries a bad robot name")?
                .to_string(),
            joint_names,
            floating_base: h.flags & handshake_flags::FLOATING_BASE != 0,
            lockstep: h.flags & handshake_flags::LOCKSTEP != 0,
            period_ns: h.period_ns,
        })
    }
}

/// Longest wait of one turn of the loop (the stop flag and timeouts are checked between).
const WAIT: Duration = Duration::from_millis(10);
/// After the state stream ends, how long commands and diagnostics may take to catch up.
const CATCH_UP: Duration = Duration::from_millis(500);

/// Waits for the next state wake-up (or `WAIT`) and drains the pending ones.
fn wait(waitset: &WaitSet<Ipc>, listener: &Listener<Ipc>) -> Result<()> {
    waitset
        .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, WAIT)
        .map_err(|e| anyhow::anyhow!("waiting for states: {e:?}"))?;
    listener
        .try_wait(|_| {})
        .map(|_| ())
        .map_err(|e| anyhow::anyhow!("draining state wake-ups: {e:?}"))
}

/// The newest driver handshake queued, if any.
fn latest_handshake(sub: &Subscriber<Ipc, Handshake, ()>) -> Result<Option<Handshake>> {
    let mut latest = None;
    loop {
        match sub.receive() {
            Ok(Some(s)) => latest = Some(*s.payload()),
            Ok(None) => return Ok(latest),
            Err(e) => bail!("receiving the driver handshake: {e:?}"),
        }
    }
}

/// A line about once a second on a terminal (`\r`-updated), else every 10 s.
struct Progress {
    tty: bool,
    start_ns: u64,
    last: Option<u64>,
}

impl Progress {
    fn show(&mut self, line: impl FnOnce(u64) -> String) {
        let secs = (now_ns() - self.start_ns) / 1_000_000_000;
        if self.last != Some(secs) && (self.tty || secs.is_multiple_of(10)) {
            self.last = Some(secs);
            let text = line(secs);
            if self.tty {
                eprint!("\r{text}   ");
            } else {
                eprintln!("{text}");
            }
        }
    }

    fn end(&self) {
        if self.tty && self.last.is_some() {
            eprintln!();
        }
    }
}

pub fn run(args: RecordArgs) -> Result<()> {
    if !(args.timeout > 0.0 && args.timeout.is_finite()) {
        bail!("--timeout must be a positive number of seconds");
    }
    if args.duration.is_some_and(|d| !(d > 0.0 && d.is_finite())) {
        bail!("--duration must be a positive number of seconds");
    }
    if args.cycles == Some(0) {
        bail!("--cycles must be at least 1");
    }
    if args.buffer == 0 {
        bail!("--buffer must be at least 1");
    }
    ipc::init_logging();
    install_termination_handler().context("installing the SIGINT/SIGTERM handler")?;
    let domain = Domain::new(&args.domain)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output directory {}", args.out.display()))?;
    let node = domain.node("wbc-record")?;
    let handshakes = subscribe::<Handshake>(
        &node,
        service::DRIVER_HANDSHAKE,
        qos::HANDSHAKE_HISTORY,
        qos::BUFFER,
    )?;
    let out = |f: &str| args.out.join(f);
    let mut states = Stream::<State>::open(&node, service::STATE, args.buffer, out(STATE_CSV))?;
    let mut commands =
        Stream::<Command>::open(&node, service::COMMAND, args.buffer, out(COMMAND_CSV))?;
    let mut diags = Stream::<Diagnostics>::open(
        &node,
        service::DIAGNOSTICS,
        args.buffer,
        out(DIAGNOSTICS_CSV),
    )?;
    let depths = [states.depth(), commands.depth(), diags.depth()];
    let listener = state_wake_listener(&node)?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| anyhow::anyhow!("cannot create a WaitSet: {e:?}"))?;
    let _guard = waitset
        .attach_notification(&listener)
        .map_err(|e| anyhow::anyhow!("cannot attach to the WaitSet: {e:?}"))?;
    eprintln!(
        "wbc record: domain '{}': waiting for a driver (queue depth: state {}, command {}, \
         diagnostics {})",
        domain.name(),
        depths[0],
        depths[1],
        depths[2]
    );
    if depths.iter().any(|&d| d < args.buffer) {
        eprintln!(
            "wbc record: the loop's services already existed with a shallower queue than \
             --buffer {}: samples are lost whenever the recorder falls that far behind (start \
             wbc record before the loop to get the full depth)",
            args.buffer
        );
    }

    let timeout_ns = (args.timeout * 1e9) as u64;
    let start = now_ns();
    let hs = loop {
        if let Some(h) = latest_handshake(&handshakes)? {
            break h;
        }
        if stop_requested() {
            bail!("interrupted before a driver appeared; nothing recorded");
        }
        if now_ns() - start > timeout_ns {
            bail!(
                "no driver handshake in domain '{}' within {} s: is wbc-plant (or a driver) \
                 running with --domain {}?",
                domain.name(),
                args.timeout,
                domain.name()
            );
        }
        wait(&waitset, &listener)?;
    };
    let robot = Robot::from_handshake(&hs)?;
    let joints = robot.joint_names.clone();
    let base = Columns {
        dof: joints.len(),
        floating: robot.floating_base,
        tasks: 0,
        levels: 0,
    };
    eprintln!(
        "wbc record: driver '{}' ({} joints, {}, period {} us), session {:016x}; recording \
         to {}",
        robot.robot,
        joints.len(),
        if robot.lockstep {
            "lockstep"
        } else {
            "realtime"
        },
        robot.period_ns / 1000,
        hs.session,
        args.out.display()
    );

    let mut sessions = vec![hs.session];
    let mut session = hs.session;
    let mut first: Option<(u64, f64)> = None;
    let mut last: (u64, f64) = (now_ns(), 0.0);
    let mut progress = Progress {
        tty: std::io::stderr().is_terminal(),
        start_ns: now_ns(),
        last: None,
    };
    let stopped_by = 'record: loop {
        wait(&waitset, &listener)?;
        while let Some(s) = states.next()? {
            let new_session = s.session != session;
            if new_session {
                if let Some(h) = latest_handshake(&handshakes)? {
                    if h.session == s.session && h.joint_names_hash != hs.joint_names_hash {
                        break 'record "the driver restarted with other joints".to_string();
                    }
                }
                session = s.session;
                sessions.push(session);
            }
            states.write(&s, base, &joints, new_session)?;
            let now = now_ns();
            first.get_or_insert((now, s.time));
            last = (now, s.time);
            if s.status & status::SHUTTING_DOWN != 0 {
                break 'record "the driver shut down".to_string();
            }
            if args.cycles.is_some_and(|n| states.seq.rows >= n) {
                break 'record format!("{} cycles recorded", states.seq.rows);
            }
        }
        commands.drain(base, &joints, None)?;
        diags.drain(base, &joints, None)?;
        let now = now_ns();
        if stop_requested() {
            break "interrupted (SIGINT/SIGTERM)".to_string();
        }
        if let (Some(d), Some((t0, _))) = (args.duration, first) {
            if now - t0 >= (d * 1e9) as u64 {
                break format!("--duration {d} s elapsed");
            }
        }
        let idle_since = first.map_or(start, |_| last.0);
        if now - idle_since > timeout_ns {
            if first.is_none() {
                bail!(
                    "driver '{}' in domain '{}' published no state within {} s (it may have \
                     stopped or died; its handshake outlives it)",
                    robot.robot,
                    domain.name(),
                    args.timeout
                );
            }
            break format!("no state for {} s (driver stopped or died)", args.timeout);
        }
        progress.show(|secs| {
            format!(
                "wbc record: {secs} s: {} states, {} commands, {} diagnostics; gaps {}/{}/{}",
                states.seq.rows,
                commands.seq.rows,
                diags.seq.rows,
                states.seq.gaps,
                commands.seq.gaps,
                diags.seq.gaps
            )
        });
    };
    progress.end();

    // Let commands and diagnostics answering the last state arrive.
    let last_state = states.seq.last_seq;
    let catch_up_until = now_ns() + CATCH_UP.as_nanos() as u64;
    loop {
        commands.drain(base, &joints, last_state)?;
        diags.drain(base, &joints, last_state)?;
        let caught_up = [commands.seq.last_seq, diags.seq.last_seq]
            .iter()
            .all(|s| s.is_some() && *s == last_state);
        if caught_up || last_state.is_none() || now_ns() > catch_up_until {
            break;
        }
        wait(&waitset, &listener)?;
    }

    let (state_r, _) = states.finish()?;
    let (command_r, _) = commands.finish()?;
    let (diag_r, truncated) = diags.finish()?;
    let (t0, p0) = first.unwrap_or(last);
    let rec = Recording {
        domain: domain.name().to_string(),
        robot,
        driver_sessions: sessions.iter().map(|s| format!("{s:016x}")).collect(),
        stopped_by,
        duration_s: (last.0 - t0) as f64 * 1e-9,
        plant_time_s: [p0, last.1],
        state: state_r,
        command: command_r,
        diagnostics: diag_r,
        diagnostics_truncated: truncated,
        notes: NOTES.to_string(),
    };
    write_json(&args.out.join(RECORDING_JSON), &rec)?;
    print!("{}", summary(&rec, &args.out));
    Ok(())
}

fn write_json(path: &Path, rec: &Recording) -> Result<()> {
    let text = serde_json::to_string_pretty(rec)?;
    std::fs::write(path, text + "\n").with_context(|| format!("cannot write {}", path.display()))
}

/// The lines printed at the end: rows, gaps and duplicates per stream.
fn summary(rec: &Recording, dir: &Path) -> String {
    let mut s = format!(
        "wbc record: stopped: {}; {:.2} s of wall clock, plant time {:.3}..{:.3} s\n",
        rec.stopped_by, rec.duration_s, rec.plant_time_s[0], rec.plant_time_s[1]
    );
    for (name, r) in [
        ("state", &rec.state),
        ("command", &rec.command),
        ("diagnostics", &rec.diagnostics),
    ] {
        let q = &r.seq;
        let range = match (q.first_seq, q.last_seq) {
            (Some(a), Some(b)) => format!("seq {a}..{b}"),
            _ => "no samples".to_string(),
        };
        s += &format!(
            "  {name:<12} {:>8} rows ({range}), gaps {} ({} missing), duplicates {}, restarts {}\n",
            q.rows, q.gaps, q.missing, q.duplicates, q.restarts
        );
        for [a, b] in q.gap_ranges.iter().take(5) {
            s += &format!("    missing seq {a}..{b}\n");
        }
    }
    let lost = rec.state.seq.missing;
    if lost > 0 {
        s += &format!(
            "  WARNING: {lost} states lost: the recorder fell behind its queue of {} (start it \
             before the loop for a deeper one)\n",
            rec.state.queue_depth
        );
    }
    let unanswered = rec.command.seq.missing.max(rec.diagnostics.seq.missing);
    if unanswered > 0 {
        let why = if rec.robot.lockstep {
            "lost by the recorder"
        } else {
            "lost by the recorder, or never answered by a controller that fell behind"
        };
        s += &format!(
            "  WARNING: {unanswered} cycles without a command or diagnostics seen: {why}\n"
        );
    }
    s += &format!("wrote {}\n", dir.display());
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consecutive_seqs_have_no_gap() {
        let mut r = SeqReport::default();
        assert!((5..10).all(|k| r.observe(k, false)));
        assert_eq!((r.rows, r.gaps, r.missing, r.duplicates), (5, 0, 0, 0));
        assert_eq!((r.first_seq, r.last_seq), (Some(5), Some(9)));
    }

    #[test]
    fn gaps_are_counted_with_their_ranges() {
        let mut r = SeqReport::default();
        for k in [0, 1, 4, 5, 9] {
            assert!(r.observe(k, false));
        }
        assert_eq!((r.gaps, r.missing), (2, 5));
        assert_eq!(r.gap_ranges, vec![[2, 3], [6, 8]]);
    }

    #[test]
    fn duplicates_are_not_written_and_restarts_are_not_gaps() {
        let mut r = SeqReport::default();
        assert!(r.observe(0, false));
        assert!(!r.observe(0, false));
        assert!(r.observe(1, false));
        // seq back to 0: a restarted driver.
        assert!(r.observe(0, false));
        // A new session jumping forward is a restart too, not a gap.
        assert!(r.observe(100, true));
        assert_eq!((r.rows, r.duplicates, r.restarts, r.gaps), (4, 1, 2, 0));
    }

    #[test]
    fn gap_list_is_bounded() {
        let mut r = SeqReport::default();
        for k in 0..(3 * MAX_LISTED_GAPS as u64) {
            r.observe(2 * k, false);
        }
        assert_eq!(r.gaps, 3 * MAX_LISTED_GAPS as u64 - 1);
        assert_eq!(r.gap_ranges.len(), MAX_LISTED_GAPS);
    }

    fn base() -> Columns {
        Columns {
            dof: 2,
            floating: true,
            tasks: 0,
            levels: 0,
        }
    }

    /// A row of every stream has as many fields as its header.
    #[test]
    fn rows_match_their_headers() {
        let joints = vec!["a".to_string(), "b".to_string()];
        let fields = |bytes: Vec<u8>| String::from_utf8(bytes).unwrap().split(',').count();
        let mut buf = Vec::new();
        let s = State::ZERO;
        assert!(s.write(&base(), &mut buf).unwrap());
        assert_eq!(fields(buf), State::header(&base(), &joints).len());

        let mut buf = Vec::new();
        assert!(Command::ZERO.write(&base(), &mut buf).unwrap());
        assert_eq!(fields(buf), Command::header(&base(), &joints).len());

        let mut d = Diagnostics::ZERO;
        d.n_tasks = 3;
        d.n_levels = 2;
        let c = d.columns(base());
        let mut buf = Vec::new();
        assert!(d.write(&c, &mut buf).unwrap());
        assert_eq!(fields(buf), Diagnostics::header(&c, &joints).len());
        // A later row with more tasks than the header has columns for is reported.
        d.n_tasks = 4;
        let mut buf = Vec::new();
        assert!(!d.write(&c, &mut buf).unwrap());
        assert_eq!(fields(buf), Diagnostics::header(&c, &joints).len());
    }
}
