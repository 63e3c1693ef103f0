//! Our loop: `wbc-plant --mode realtime` and `wbc-controller` started in a fresh domain
//! with the run's period, cores, priority and wait strategy, each dumping its statistics
//! at exit to `--stats-out` (format: [`super::stats`]); then the dumps' sequence
//! accounting is checked.

use super::report::Report;
use super::{log_file, remove_domain, sibling, stats, stop_child, supervise, LatencyArgs};
use super::{RssWatch, ROLE_CONTROLLER, ROLE_PLANT};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

/// Start both processes, let them run for `--duration` (or until Ctrl-C or one exits),
/// stop them with SIGINT and read what they measured into `report`.
pub fn measure(args: &LatencyArgs, domain: &str, report: &mut Report) -> Result<()> {
    let (plant_exe, controller_exe) = (sibling("wbc-plant")?, sibling("wbc-controller")?);
    for exe in [&plant_exe, &controller_exe] {
        if !exe.is_file() {
            report.skipped.insert(
                "ours".into(),
                format!(
                    "{} not found (build the workspace: cargo build --release)",
                    exe.display()
                ),
            );
            return Ok(());
        }
    }
    let mut procs = Vec::new();
    for (role, exe, cpu) in [
        (ROLE_PLANT, &plant_exe, args.cpu_plant),
        (ROLE_CONTROLLER, &controller_exe, args.cpu_controller),
    ] {
        let stats_path = args.out.join(format!("{role}.stats.json"));
        let _ = std::fs::remove_file(&stats_path);
        let mut cmd = command(args, role, exe, cpu, domain);
        cmd.arg("--stats-out").arg(&stats_path);
        report
            .commands
            .insert(role.into(), format!("{cmd:?}").replace('"', ""));
        cmd.stdout(log_file(&args.out, role)?)
            .stderr(log_file(&args.out, &format!("{role}.err"))?);
        let child = supervise::Child::spawn(role, &mut cmd)
            .with_context(|| format!("cannot start {}", exe.display()))?;
        let rss = RssWatch::new(child.pid());
        procs.push((role, child, stats_path, rss));
    }
    let mut early_exit = None;
    supervise("ours (plant + controller)", args.duration, || {
        for (role, child, _, rss) in procs.iter_mut() {
            rss.sample();
            if let Ok(Some(status)) = child.try_wait() {
                early_exit = Some(format!(
                    "{role} exited early ({status}); see {role}.err.log"
                ));
                return true;
            }
        }
        false
    });
    // The plant first: its final state tells the controller it is going.
    let mut counters = BTreeMap::new();
    let mut failure = None;
    for (role, mut child, stats_path, mut rss) in procs {
        rss.read_now();
        report.rss_kib.insert(role.into(), rss.range());
        stop_child(&mut child, Duration::from_secs(5))?;
        match stats::read(&stats_path) {
            Ok(s) => {
                for (name, h) in s.histograms {
                    report.histograms.push((format!("{role}.{name}"), h));
                }
                report.rt_setup.insert(role.into(), s.rt_setup);
                counters.insert(role, s.counters.clone());
                report.counters.insert(role.into(), s.counters);
            }
            Err(e) => failure = Some(e),
        }
    }
    remove_domain(domain);
    if let Some(why) = early_exit {
        bail!(why);
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let empty = BTreeMap::new();
    let plant = counters.get(ROLE_PLANT).unwrap_or(&empty);
    let controller = counters.get(ROLE_CONTROLLER).unwrap_or(&empty);
    let checks = accounting(plant, controller, |name| {
        report.histogram_len(name).unwrap_or(0)
    });
    report.accounting.extend(checks);
    Ok(())
}

/// The command line of one of the loop's processes (without `--stats-out`).
fn command(
    args: &LatencyArgs,
    role: &str,
    exe: &std::path::Path,
    cpu: Option<usize>,
    domain: &str,
) -> Command {
    let mut cmd = Command::new(exe);
    if role == ROLE_PLANT {
        cmd.args(["--mode", "realtime"]);
    }
    cmd.args(["--domain", domain, "--period-us"])
        .arg(args.period_us.to_string());
    let rt = args.rt(cpu);
    if let Some(cpu) = rt.cpu {
        cmd.arg(format!("--cpu={cpu}"));
    }
    if let Some(prio) = rt.fifo {
        cmd.arg(format!("--fifo={prio}"));
    }
    cmd.args(rt.passthrough_flags());
    if let Some(urdf) = &args.urdf {
        cmd.arg("--urdf").arg(urdf);
    }
    if role == ROLE_CONTROLLER {
        if args.gravity_pd {
            cmd.arg("--gravity-pd");
        } else if let Some(b) = &args.behavior {
            cmd.arg("--behavior").arg(b);
        }
    }
    cmd
}

/// The sequence accounting of one run, each check named by what must add up: every state
/// the plant sent is answered in time, missed, or was sent before a controller or at the
/// stop; every histogram holds one sample per event it times; the controller's states
/// span its first to last seq with the gaps counted lost; neither side saw more than the
/// other sent. `hist_len` gives a histogram's sample count ("plant.round_trip").
pub fn accounting(
    plant: &BTreeMap<String, u64>,
    controller: &BTreeMap<String, u64>,
    hist_len: impl Fn(&str) -> u64,
) -> Vec<(String, bool)> {
    let p = |k: &str| plant.get(k).copied();
    let c = |k: &str| controller.get(k).copied();
    let checks: [(&str, Option<bool>); 8] = [
        (
            "plant: states = answered + deadline misses + before a controller + at the stop",
            (|| {
                Some(
                    p("states")?
                        == p("answered")?
                            + p("deadline_misses")?
                            + p("no_controller")?
                            + p("unanswered_at_stop")?,
                )
            })(),
        ),
        (
            "plant: round-trip samples (with and without compute) = answered",
            p("answered").map(|n| {
                hist_len("plant.round_trip") == n && hist_len("plant.round_trip_excl_compute") == n
            }),
        ),
        (
            "plant: wake-up samples = states, period samples = states - 1",
            p("states").map(|n| {
                hist_len("plant.wake_lateness") == n
                    && hist_len("plant.cycle_period") == n.saturating_sub(1)
                    && hist_len("plant.period_jitter") == n.saturating_sub(1)
            }),
        ),
        (
            "plant: releases on the period grid (schedule error 0)",
            p("schedule_error_ns").map(|e| e == 0),
        ),
        (
            "controller: compute, state-age and wake-up samples = cycles",
            c("cycles").map(|n| {
                ["compute", "state_age", "wake_lateness"]
                    .iter()
                    .all(|h| hist_len(&format!("controller.{h}")) == n)
            }),
        ),
        (
            "controller: in-order states + lost = last seq - first seq + 1 (one driver)",
            (|| {
                let in_order = c("cycles")? - c("out_of_order")?;
                Some(
                    c("drivers")? == 1
                        && in_order + c("lost")? == c("last_seq")? - c("first_seq")? + 1,
                )
            })(),
        ),
        (
            "controller saw no seq the plant did not send (last seq <= plant states: \
             states 0..states - 1, then the shutdown notice)",
            (|| Some(c("last_seq")? <= p("states")?))(),
        ),
        (
            "plant answered no more states than the controller computed",
            (|| Some(p("answered")? <= c("cycles")?))(),
        ),
    ];
    checks
        .into_iter()
        .map(|(name, ok)| (name.to_string(), ok.unwrap_or(false)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(pairs: &[(&str, u64)]) -> BTreeMap<String, u64> {
        pairs.iter().map(|&(k, v)| (k.to_string(), v)).collect()
    }

    #[test]
    fn accounting_adds_up_or_says_what_does_not() {
        let plant = map(&[
            ("states", 100),
            ("answered", 90),
            ("deadline_misses", 6),
            ("no_controller", 3),
            ("unanswered_at_stop", 1),
            ("schedule_error_ns", 0),
            ("cycles", 99),
        ]);
        let controller = map(&[
            ("cycles", 95),
            ("out_of_order", 0),
            ("lost", 2),
            ("first_seq", 3),
            ("last_seq", 99),
            ("drivers", 1),
        ]);
        let lens = |name: &str| match name {
            "plant.round_trip" | "plant.round_trip_excl_compute" => 90,
            "plant.wake_lateness" => 100,
            "plant.cycle_period" | "plant.period_jitter" => 99,
            _ => 95,
        };
        let checks = accounting(&plant, &controller, lens);
        assert!(checks.iter().all(|c| c.1), "{checks:?}");
        let mut wrong = controller.clone();
        wrong.insert("lost".into(), 3);
        let checks = accounting(&plant, &wrong, lens);
        let failed: Vec<_> = checks.iter().filter(|c| !c.1).collect();
        assert_eq!(failed.len(), 1, "{failed:?}");
        assert!(failed[0].0.contains("lost"));
        // A missing counter fails its checks rather than passing them.
        let checks = accounting(&BTreeMap::new(), &controller, lens);
        assert!(checks
            .iter()
            .filter(|c| c.0.starts_with("plant"))
            .all(|c| !c.1));
    }
}
