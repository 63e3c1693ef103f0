//! `wbc latency`: latency and jitter of the plant–controller loop ([`ours`]), measured
//! side by side with its floors in one run: a raw iceoryx2 ping-pong over the same ports,
//! cores and wait strategy ([`floor`]) and cyclictest at the same period, priority and
//! core ([`cyclictest`]). Phases run one after the other so they never disturb each other:
//! ours, then the ping-pong, then cyclictest. Outputs: a table (stdout and `table.txt`),
//! ours/floor ratios, sequence accounting, one `.hgrm` per histogram, `summary.json` and
//! `latency.png`.

mod attach;
mod cyclictest;
mod floor;
mod ours;
mod report;
mod stats;

use anyhow::{bail, Context, Result};
use clap::Args;
use controller::rt::ipc::{init_logging, Domain};
use controller::rt::options::RtArgs;
use controller::rt::signal::{install_termination_handler, stop_requested};
use report::Report;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Flags of `wbc latency`.
#[derive(Debug, Args)]
pub struct LatencyArgs {
    /// How long each phase measures (ours, the ping-pong floor, cyclictest): 30s, 10m, 500ms.
    #[arg(long, default_value = "30s", value_parser = parse_duration)]
    duration: Duration,
    /// Control period in µs, for the loops and both floors.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(50..=1_000_000))]
    period_us: u64,
    /// CPU of the plant's loop (and of the floor's ping side).
    #[arg(long, value_name = "N")]
    cpu_plant: Option<usize>,
    /// CPU of the controller's loop (and of the floor's pong side and of cyclictest).
    #[arg(long, value_name = "M")]
    cpu_controller: Option<usize>,
    /// SCHED_FIFO priority of every measured loop and of cyclictest (1-99); reported, not
    /// fatal, when not permitted.
    #[arg(long, value_name = "PRIO", value_parser = clap::value_parser!(i32).range(1..=99))]
    fifo: Option<i32>,
    /// Busy-poll instead of blocking on the iceoryx2 event, in the loops and the ping-pong.
    #[arg(long)]
    spin: bool,
    /// Hybrid wait in the loops and the ping-pong: the controller (and the pong) sleep on
    /// the clock until US µs before the next state is due, then busy-poll; replies are
    /// busy-polled.
    #[arg(long, value_name = "US", conflicts_with = "spin",
          value_parser = clap::value_parser!(u64).range(1..=100_000))]
    hybrid_us: Option<u64>,
    /// Hold /dev/cpu_dma_latency at 0 while measuring (in every phase, cyclictest included;
    /// without it cyclictest runs with --default-system so both sides match).
    #[arg(long)]
    dma_latency: bool,
    /// Measure the loop already running in this iceoryx2 domain instead of starting one:
    /// transport, compute, age and the plant's period from the stamps the State and
    /// Command messages carry ("wire.*" histograms; no ratios, since the plant's own
    /// receive time and release are not on the wire). The floors still run, beside it.
    #[arg(long, value_name = "D", conflicts_with_all = ["urdf", "behavior", "gravity_pd"])]
    domain: Option<String>,
    /// Robot URDF for plant and controller (default: the built-in humanoid).
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// The controller's behavior: a built-in name (paper-eq31, paper-eq29) or a TOML
    /// file (default: the controller's own, paper-eq31).
    #[arg(long, value_name = "NAME|FILE")]
    behavior: Option<String>,
    /// Run the controller's stand-in law (gravity compensation + joint PD) instead of a
    /// behavior.
    #[arg(long, conflicts_with = "behavior")]
    gravity_pd: bool,
    /// Directory for the outputs (created).
    #[arg(long, default_value = "latency-out", value_name = "DIR")]
    out: PathBuf,
    /// How long the two floors measure (default: --duration).
    #[arg(long, value_parser = parse_duration)]
    floor_duration: Option<Duration>,
    /// Skip measuring our loop (floors only).
    #[arg(long)]
    no_ours: bool,
    /// Skip the iceoryx2 ping-pong floor.
    #[arg(long)]
    no_pingpong: bool,
    /// Skip cyclictest.
    #[arg(long)]
    no_cyclictest: bool,
    /// Internal: run as the floor's pong process in this iceoryx2 domain.
    #[arg(long, hide = true, value_name = "DOMAIN")]
    floor_pong: Option<String>,
}

/// Parse `500ms`, `30s`, `10m`, `2h` or a bare number of seconds (fractions allowed).
fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let split = s
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(s.len());
    let (number, unit) = s.split_at(split);
    let value: f64 = number
        .parse()
        .map_err(|_| format!("'{s}' is not a duration (like 500ms, 30s, 10m)"))?;
    let scale = match unit {
        "ms" => 1e-3,
        "" | "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        _ => return Err(format!("unknown unit '{unit}' in '{s}' (ms, s, m, h)")),
    };
    Duration::try_from_secs_f64(value * scale).map_err(|e| format!("'{s}': {e}"))
}

impl LatencyArgs {
    fn rt(&self, cpu: Option<usize>) -> RtArgs {
        RtArgs {
            cpu,
            fifo: self.fifo,
            no_mlock: false,
            dma_latency: self.dma_latency,
            spin: self.spin,
            hybrid_us: self.hybrid_us,
        }
    }

    fn period_ns(&self) -> u64 {
        self.period_us * 1000
    }

    fn floor_duration(&self) -> Duration {
        self.floor_duration.unwrap_or(self.duration)
    }
}

pub fn run(args: LatencyArgs) -> Result<()> {
    init_logging();
    if let Some(domain) = &args.floor_pong {
        return floor::pong(
            &Domain::new(domain)?,
            &args.rt(args.cpu_controller),
            args.period_ns(),
        );
    }
    install_termination_handler().context("cannot install the Ctrl-C handler")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut report = Report {
        config: json!({
            "duration_s": args.duration.as_secs_f64(),
            "floor_duration_s": args.floor_duration().as_secs_f64(),
            "period_us": args.period_us,
            "cpu_plant": args.cpu_plant,
            "cpu_controller": args.cpu_controller,
            "fifo": args.fifo,
            "wait": match (args.spin, args.hybrid_us) {
                (true, _) => "spin".to_string(),
                (false, Some(us)) => format!("hybrid {us} µs"),
                (false, None) => "event".to_string(),
            },
            "dma_latency": args.dma_latency,
            "attached_domain": args.domain,
            "behavior": match (&args.domain, args.gravity_pd) {
                (Some(_), _) => None,
                (None, true) => Some("gravity-pd".to_string()),
                (None, false) => Some(args.behavior.clone().unwrap_or_else(|| "paper-eq31".into())),
            },
            "command": std::env::args().collect::<Vec<_>>().join(" "),
        }),
        ..Report::default()
    };
    let tag = std::process::id();
    let phases: [(&str, bool); 3] = [
        ("ours", args.no_ours),
        ("pingpong", args.no_pingpong),
        ("cyclictest", args.no_cyclictest),
    ];
    for (phase, off) in phases {
        if off {
            report
                .skipped
                .insert(phase.into(), "disabled by flag".into());
            continue;
        }
        if stop_requested() {
            report
                .skipped
                .insert(phase.into(), "interrupted (Ctrl-C)".into());
            continue;
        }
        let outcome = match phase {
            "ours" => match &args.domain {
                Some(domain) => attach::measure(&args, domain, &mut report),
                None => ours::measure(&args, &format!("wbclat{tag}"), &mut report),
            },
            "pingpong" => measure_pingpong(&args, &format!("wbclat{tag}f"), &mut report),
            _ => measure_cyclictest(&args, &mut report),
        };
        if let Err(e) = outcome {
            eprintln!("wbc latency: {phase}: {e:#}");
            report
                .skipped
                .insert(phase.into(), format!("failed: {e:#}"));
        }
    }
    report.interrupted = stop_requested();
    report.write(&args.out)?;
    println!("{}", report.table());
    print!("{}", report.ratio_table());
    print!("{}", report.accounting_table());
    for (phase, why) in &report.skipped {
        println!("skipped {phase}: {why}");
    }
    println!("outputs in {}", args.out.display());
    Ok(())
}

/// Print a progress line about once a second until `done()` or `total` elapsed (then
/// false) or Ctrl-C (then true); `\r`-updated on a terminal, else a line at the start and
/// every 10 s.
fn supervise(label: &str, total: Duration, mut done: impl FnMut() -> bool) -> bool {
    // SAFETY: isatty only inspects the descriptor.
    let tty = unsafe { libc::isatty(2) } == 1;
    let start = Instant::now();
    let mut last = u64::MAX;
    loop {
        if stop_requested() {
            if tty {
                eprintln!();
            }
            return true;
        }
        let elapsed = start.elapsed();
        if done() || elapsed >= total {
            if tty {
                eprintln!();
            }
            return false;
        }
        let secs = elapsed.as_secs();
        if secs != last && (tty || secs.is_multiple_of(10)) {
            last = secs;
            let line = format!("wbc latency: {label}: {secs}/{} s", total.as_secs());
            if tty {
                eprint!("\r{line}   ");
            } else {
                eprintln!("{line}");
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Ask a child to stop (SIGINT, so it writes what it measured), wait up to `grace`, then kill.
fn stop_child(child: &mut supervise::Child, grace: Duration) -> Result<std::process::ExitStatus> {
    Ok(child.stop(libc::SIGINT, grace)?.0)
}

/// Resident set size of process `pid` in KiB (from /proc/PID/status).
fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// A child's resident memory one second after it started and the last value read.
struct RssWatch {
    pid: u32,
    started: Instant,
    first: Option<u64>,
    last: Option<u64>,
    read_at: Option<Instant>,
}

impl RssWatch {
    fn new(pid: u32) -> Self {
        RssWatch {
            pid,
            started: Instant::now(),
            first: None,
            last: None,
            read_at: None,
        }
    }

    /// Read /proc at most once a second, from the first second on.
    fn sample(&mut self) {
        let due = self
            .read_at
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
        if !due || self.started.elapsed() < Duration::from_secs(1) {
            return;
        }
        self.read_now();
    }

    /// Read /proc now (the last reading, before the process is stopped).
    fn read_now(&mut self) {
        self.read_at = Some(Instant::now());
        if let Some(kib) = rss_kib(self.pid) {
            self.first.get_or_insert(kib);
            self.last = Some(kib);
        }
    }

    /// [start, end]: one second after the start (or the end, for shorter runs) and the
    /// last reading.
    fn range(&self) -> [Option<u64>; 2] {
        [self.first, self.last]
    }
}

/// Remove what is left of one of our private (pid-named) domains once its processes are
/// gone.
fn remove_domain(name: &str) {
    if let Ok(domain) = Domain::new(name) {
        domain.remove_files();
    }
}

/// The `rt:` lines a child printed about its real-time setup.
fn rt_lines(log: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines()
        .filter_map(|l| l.strip_prefix("rt: "))
        .map(str::to_string)
        .collect()
}

/// Standard error of a child into `dir/<name>.log`.
fn log_file(dir: &Path, name: &str) -> Result<Stdio> {
    let path = dir.join(format!("{name}.log"));
    let f = std::fs::File::create(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    Ok(Stdio::from(f))
}

/// Names of our loop's processes, prefixes of their histograms and counters.
const ROLE_PLANT: &str = "plant";
const ROLE_CONTROLLER: &str = "controller";

fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the wbc executable")?;
    Ok(exe.with_file_name(name))
}

/// The iceoryx2 ping-pong floor: pong child on the controller's core, ping thread on the
/// plant's.
fn measure_pingpong(args: &LatencyArgs, domain: &str, report: &mut Report) -> Result<()> {
    // This very executable, even when a rebuild replaced the file during a long run.
    let own = Path::new("/proc/self/exe");
    let exe = if own.exists() {
        own.to_path_buf()
    } else {
        std::env::current_exe().context("cannot locate the wbc executable")?
    };
    let mut cmd = Command::new(&exe);
    cmd.args(["latency", "--floor-pong", domain, "--period-us"])
        .arg(args.period_us.to_string());
    if let Some(cpu) = args.cpu_controller {
        cmd.arg(format!("--cpu-controller={cpu}"));
    }
    if let Some(prio) = args.fifo {
        cmd.arg(format!("--fifo={prio}"));
    }
    cmd.args(args.rt(None).passthrough_flags());
    cmd.stdout(Stdio::null())
        .stderr(log_file(&args.out, "pingpong-pong.err")?);
    let mut pong = supervise::Child::spawn("pingpong-pong", &mut cmd)
        .context("cannot start the floor's pong process")?;
    let rt = args.rt(args.cpu_plant);
    let (period_ns, duration_ns) = (args.period_ns(), args.floor_duration().as_nanos() as u64);
    let name = domain.to_string();
    let ping = std::thread::Builder::new()
        .name("floor-ping".into())
        .spawn(move || -> Result<floor::FloorResult> {
            floor::ping(&Domain::new(&name)?, &rt, period_ns, duration_ns, None)
        })
        .context("cannot start the ping thread")?;
    let mut rss = RssWatch::new(pong.pid());
    // The ping ends by itself at the duration (or on Ctrl-C); allow it the connect time.
    supervise(
        "floor: iceoryx2 ping-pong",
        args.floor_duration() + Duration::from_secs(15),
        || {
            rss.sample();
            ping.is_finished()
        },
    );
    let result = ping
        .join()
        .map_err(|_| anyhow::anyhow!("the ping thread panicked"));
    rss.read_now();
    stop_child(&mut pong, Duration::from_secs(3))?;
    remove_domain(domain);
    report.rt_setup.insert(
        "pingpong-pong".into(),
        rt_lines(&args.out.join("pingpong-pong.err.log")),
    );
    let r = result??;
    report.rss_kib.insert("pingpong-pong".into(), rss.range());
    report.rt_setup.insert("pingpong-ping".into(), r.rt_report);
    report.accounting.insert(
        "floor: sent = round trips + lost".into(),
        r.sent == r.round_trip.len() + r.lost,
    );
    report.counters.insert(
        "floor".into(),
        [
            ("sent", r.sent),
            ("lost", r.lost),
            ("stale", r.stale),
            ("skipped_periods", r.skipped_periods),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
    );
    report
        .histograms
        .push(("floor.round_trip".into(), r.round_trip));
    Ok(())
}

/// cyclictest on the controller's core at the same period and priority, when installed.
fn measure_cyclictest(args: &LatencyArgs, report: &mut Report) -> Result<()> {
    let Some(exe) = cyclictest::find() else {
        let why = "cyclictest not installed (Debian: apt-get install rt-tests)";
        println!("skipped: {why}");
        report.skipped.insert("cyclictest".into(), why.into());
        return Ok(());
    };
    let run = cyclictest::Run {
        period_us: args.period_us,
        duration: args.floor_duration(),
        cpu: args.cpu_controller,
        fifo: args.fifo,
        cpu_dma_latency: args.dma_latency,
    };
    let histfile = args.out.join("cyclictest.hist");
    let _ = std::fs::remove_file(&histfile);
    let mut cmd = cyclictest::command(&exe, &run, &histfile);
    report
        .commands
        .insert("cyclictest".into(), format!("{cmd:?}").replace('"', ""));
    cmd.stdout(log_file(&args.out, "cyclictest")?)
        .stderr(log_file(&args.out, "cyclictest.err")?);
    let mut child = supervise::Child::spawn("cyclictest", &mut cmd)
        .with_context(|| format!("cannot run {}", exe.display()))?;
    let mut finished = None;
    supervise(
        "floor: cyclictest",
        run.duration + Duration::from_secs(5),
        || {
            finished = child.try_wait().ok().flatten();
            finished.is_some()
        },
    );
    let status = match finished {
        Some(s) => s,
        None => stop_child(&mut child, Duration::from_secs(3))?,
    };
    if !status.success() && !stop_requested() {
        let err = std::fs::read_to_string(args.out.join("cyclictest.err.log")).unwrap_or_default();
        bail!("cyclictest failed ({status}): {}", err.trim());
    }
    let outcome = cyclictest::collect(&histfile)?;
    report.counters.insert(
        "cyclictest".into(),
        [("overflows".to_string(), outcome.overflows)]
            .into_iter()
            .collect(),
    );
    report
        .histograms
        .push(("cyclictest.latency".into(), outcome.latency));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_duration;
    use std::time::Duration;

    #[test]
    fn durations() {
        assert_eq!(parse_duration("30s"), Ok(Duration::from_secs(30)));
        assert_eq!(parse_duration("10m"), Ok(Duration::from_secs(600)));
        assert_eq!(parse_duration("500ms"), Ok(Duration::from_millis(500)));
        assert_eq!(parse_duration("1.5"), Ok(Duration::from_millis(1500)));
        assert_eq!(parse_duration("2h"), Ok(Duration::from_secs(7200)));
        assert!(parse_duration("5 parsecs").is_err());
        assert!(parse_duration("s").is_err());
    }
}
