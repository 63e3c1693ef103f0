//! `wbc record`: subscribes to the state, command and diagnostics of a running loop and
//! writes one CSV per stream (one row per cycle, named columns with units) plus
//! `recording.json` (robot, joint names, rows, sequence gaps and duplicates per stream).
//!
//! No sample is lost as long as the recorder keeps within its queue depth of the loop: it
//! wakes on every state, drains each subscriber until empty and writes through a buffer.
//! iceoryx2 fixes the depth when a service is created, so a recorder started before the
//! loop creates the services with `--buffer` samples; attached to a running loop it gets
//! the depth the loop made them with, and any loss shows up as gaps in `seq`.
//!
//! Here: the CLI, the recording loop and `recording.json`; [`schema`]: the CSV columns and
//! rows; [`link`]: the iceoryx2 side; [`sequence`]: the `seq` accounting.

mod link;
mod schema;
mod sequence;

pub use schema::col;
pub use sequence::SeqReport;

use anyhow::{bail, Context, Result};
use clap::Args;
use controller::rt::clock::now_ns;
use controller::rt::ipc::{self, Domain, Ipc};
use controller::rt::signal::{install_termination_handler, stop_requested};
use iceoryx2::prelude::*;
use link::{latest_handshake, state_wake_listener, subscribe, wait, Stream};
use schema::Columns;
use serde::{Deserialize, Serialize};
use shm_types::{
    decode_name, handshake_flags, qos, service, status, Command, Diagnostics, Handshake, State,
};
use std::io::IsTerminal;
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

/// What the driver's handshake says about the recording.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Robot {
    pub robot: String,
    pub joint_names: Vec<String>,
    pub floating_base: bool,
    pub lockstep: bool,
    pub period_ns: u64,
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

/// After the state stream ends, how long commands and diagnostics may take to catch up.
const CATCH_UP: Duration = Duration::from_millis(500);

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
