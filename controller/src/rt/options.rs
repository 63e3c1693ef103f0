//! Real-time options shared by both binaries: CPU pinning, SCHED_FIFO, locked memory,
//! `/dev/cpu_dma_latency`, busy-poll. Failures to get a privilege are reported, not fatal.

use std::fs::File;
use std::io::Write;

/// The RT flags of `wbc-plant` and `wbc-controller` (flattened into their CLIs).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RtArgs {
    /// Pin the RT thread to this CPU core (core_affinity).
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Run the RT thread under SCHED_FIFO at this priority (1-99). Needs CAP_SYS_NICE or an
    /// rtprio limit; when not permitted the run continues under SCHED_OTHER and says so.
    #[arg(long, value_name = "PRIO", value_parser = clap::value_parser!(i32).range(1..=99))]
    pub fifo: Option<i32>,
    /// Do not lock memory (by default mlockall(MCL_CURRENT|MCL_FUTURE) and a prefaulted stack).
    #[arg(long)]
    pub no_mlock: bool,
    /// Write 0 to /dev/cpu_dma_latency while running (as cyclictest does): the CPU stays out
    /// of deep idle states, which cuts wake-up latency.
    #[arg(long)]
    pub dma_latency: bool,
    /// Busy-poll the subscriber instead of sleeping on the iceoryx2 event (lowest latency,
    /// burns a core).
    #[arg(long)]
    pub spin: bool,
    /// Sleep on the clock until this many µs before the next message is due (from the last
    /// one's stamp and the period), then busy-poll; short waits (for a reply) are busy-polled
    /// too. The timer's wake-up latency moves off the critical path for US µs of spinning a
    /// period. Falls back to the event while the schedule is unknown (first message,
    /// lockstep).
    #[arg(long, value_name = "US", conflicts_with = "spin",
          value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub hybrid_us: Option<u64>,
}

/// What applying [`RtArgs`] achieved; keep it alive for the run (it holds the
/// `/dev/cpu_dma_latency` file open).
#[derive(Debug)]
pub struct RtSetup {
    /// One line per option: applied, or why not.
    pub report: Vec<String>,
    _dma_latency: Option<File>,
}

/// Stack bytes touched up front so the first cycles take no page faults.
const PREFAULT_STACK: usize = 256 * 1024;

#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; PREFAULT_STACK];
    for i in (0..PREFAULT_STACK).step_by(4096) {
        // SAFETY: in bounds; volatile so the writes are not optimised away.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    std::hint::black_box(&buf);
}

impl RtArgs {
    /// Waits for a reply (short, bounded) busy-poll: with --spin, and with --hybrid-us.
    pub fn poll_replies(&self) -> bool {
        self.spin || self.hybrid_us.is_some()
    }

    /// The hybrid wait's margin in ns.
    pub fn hybrid_ns(&self) -> Option<u64> {
        self.hybrid_us.map(|us| us * 1000)
    }

    /// The flags that reproduce these options on a child's command line (cpu and fifo
    /// aside).
    pub fn passthrough_flags(&self) -> Vec<String> {
        let mut flags = Vec::new();
        if self.spin {
            flags.push("--spin".to_string());
        }
        if let Some(us) = self.hybrid_us {
            flags.push(format!("--hybrid-us={us}"));
        }
        if self.dma_latency {
            flags.push("--dma-latency".to_string());
        }
        flags
    }

    /// Applies the options to the calling thread (call it from the RT thread).
    pub fn apply(&self) -> RtSetup {
        let mut report = Vec::new();
        // Timed waits end within 1 µs of their deadline instead of the default 50 µs slack.
        // SAFETY: plain prctl on the calling thread.
        unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1000 as libc::c_ulong) };
        if let Some(cpu) = self.cpu {
            let ok = core_affinity::get_core_ids()
                .and_then(|ids| ids.into_iter().find(|c| c.id == cpu))
                .map(core_affinity::set_for_current)
                .unwrap_or(false);
            report.push(if ok {
                format!("pinned to CPU {cpu}")
            } else {
                format!(
                    "could not pin to CPU {cpu} (no such core, or not allowed); running unpinned"
                )
            });
        }
        if let Some(prio) = self.fifo {
            let param = libc::sched_param {
                sched_priority: prio,
            };
            // SAFETY: valid parameter struct; pid 0 is the calling thread.
            let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
            report.push(if rc == 0 {
                format!("SCHED_FIFO priority {prio}")
            } else {
                let e = std::io::Error::last_os_error();
                if e.raw_os_error() == Some(libc::EPERM) {
                    format!(
                        "SCHED_FIFO priority {prio} not permitted (EPERM): needs root, CAP_SYS_NICE \
                         or an rtprio limit in /etc/security/limits.conf; continuing under SCHED_OTHER"
                    )
                } else {
                    format!("SCHED_FIFO priority {prio} failed ({e}); continuing under SCHED_OTHER")
                }
            });
        }
        if !self.no_mlock {
            // SAFETY: plain syscall with constant flags.
            let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
            if rc == 0 {
                prefault_stack();
                report.push("memory locked (mlockall), stack prefaulted".into());
            } else {
                let e = std::io::Error::last_os_error();
                prefault_stack();
                report.push(format!(
                    "mlockall failed ({e}): raise RLIMIT_MEMLOCK (ulimit -l) or grant CAP_IPC_LOCK; \
                     continuing with pageable memory"
                ));
            }
        }
        let mut dma = None;
        if self.dma_latency {
            match File::options()
                .write(true)
                .open("/dev/cpu_dma_latency")
                .and_then(|mut f| f.write_all(&0i32.to_ne_bytes()).map(|_| f))
            {
                Ok(f) => {
                    report.push("/dev/cpu_dma_latency held at 0 µs".into());
                    dma = Some(f);
                }
                Err(e) => report.push(format!(
                    "cannot write /dev/cpu_dma_latency ({e}): needs root; wake-ups stay slower"
                )),
            }
        }
        report.push(match (self.spin, self.hybrid_us) {
            (true, _) => "wait: busy-poll".into(),
            (false, Some(us)) => {
                format!("wait: sleep until {us} µs before the next message is due, then busy-poll")
            }
            (false, None) => "wait: iceoryx2 event".into(),
        });
        RtSetup {
            report,
            _dma_latency: dma,
        }
    }
}

/// The robot both binaries load; they must agree (the handshake checks it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Robot {
    /// The built-in 24-joint humanoid (floating base, feet on the ground).
    Humanoid,
    /// The built-in 7-joint fixed-base arm.
    Arm7,
}

/// Flags every loop participant shares: the domain, the robot, the RT options.
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// iceoryx2 domain (its `global.prefix`): processes see each other only within one
    /// domain, so several robots or tests can run side by side.
    #[arg(long, default_value = "default", value_name = "NAME")]
    pub domain: String,
    /// Built-in robot model (ignored with --urdf).
    #[arg(long, value_enum, default_value_t = Robot::Humanoid)]
    pub robot: Robot,
    /// Load the robot from this URDF file instead of a built-in one.
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<std::path::PathBuf>,
    /// With --urdf or the humanoid: weld the base to the world instead of a floating base.
    /// With --urdf and neither this nor --floating-base, the URDF decides: a floating base
    /// when it has sole frames (links named `*sole*`) to stand on, else a fixed one (an arm,
    /// bolted down); the choice is printed.
    #[arg(long, conflicts_with = "floating_base")]
    pub fixed_base: bool,
    /// With --urdf: a floating base even when the URDF has no sole frames.
    #[arg(long)]
    pub floating_base: bool,
    #[command(flatten)]
    pub rt: RtArgs,
}

impl CommonArgs {
    /// The robot model the flags name, its loader warnings printed (one line each).
    /// Refused here, though the library loads them: a model with nothing that moves, or a
    /// singular mass matrix (the plant and the controller invert it).
    pub fn model(&self) -> Result<crate::model::Model, crate::model::ModelError> {
        use crate::model::{builtin, BaseKind, Model};
        let base = if self.fixed_base {
            BaseKind::Fixed
        } else {
            BaseKind::Floating
        };
        let model = match (&self.urdf, self.robot) {
            (Some(path), _) => {
                // Bounded: `--urdf /dev/zero` is an error, not a machine out of memory.
                let xml = super::input::read_text_file(path, super::input::MAX_TEXT_FILE).map_err(
                    |e| crate::model::ModelError::Io {
                        path: path.display().to_string(),
                        source: std::io::Error::other(e),
                    },
                )?;
                let model = Model::from_urdf_str(&xml, base)?;
                if self.fixed_base || self.floating_base {
                    Ok(model)
                } else {
                    let (model, note) = base_from_soles(model, &xml)?;
                    eprintln!("note: {}: {note}", path.display());
                    Ok(model)
                }
            }
            (None, Robot::Humanoid) => Model::from_urdf_str(builtin::HUMANOID24_URDF, base),
            (None, Robot::Arm7) => Model::from_urdf_str(builtin::ARM7_URDF, BaseKind::Fixed),
        }?;
        for w in &model.warnings {
            eprintln!("warning: {w}");
        }
        if model.nv == 0 {
            return Err(crate::model::ModelError::NothingMoves);
        }
        model.check_invertible()?;
        Ok(model)
    }
}

/// The base a URDF gets when no flag names one: floating when it has sole frames
/// ([`Model::sole_frames`](crate::model::Model::sole_frames)) to stand on, else fixed.
/// `model` is the URDF (`xml`) loaded with a floating base; returns the model to use and
/// a line saying what was chosen and why.
pub fn base_from_soles(
    model: crate::model::Model,
    xml: &str,
) -> Result<(crate::model::Model, String), crate::model::ModelError> {
    use crate::model::{BaseKind, Model};
    let soles = model.sole_frame_names();
    if soles.is_empty() {
        let fixed = Model::from_urdf_str(xml, BaseKind::Fixed)?;
        Ok((
            fixed,
            "no sole frame (a link named *sole*) to stand on, so the base is welded to \
             the world (--floating-base floats it)"
                .to_string(),
        ))
    } else {
        let note = format!(
            "a floating base, standing on its sole frames {} (--fixed-base welds it)",
            soles.join(", ")
        );
        Ok((model, note))
    }
}
