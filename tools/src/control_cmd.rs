//! `wbc control bench`: the cost of one controller cycle.

use anyhow::Result;
use clap::{Args, Subcommand};
use controller::control::behavior::PaperOrder;
use controller::control::spec::paper_sec5;
use controller::control::SupportSpace;
use controller::model::{builtin, configuration, dynamics, kinematics, BaseKind, Data};
use std::hint::black_box;
use std::time::Instant;

#[derive(Args)]
pub struct ControlArgs {
    #[command(subcommand)]
    command: ControlCommand,
}

#[derive(Subcommand)]
enum ControlCommand {
    /// Time one control cycle (model update + the paper's 4-level behavior, floating base
    /// in double support, built-in humanoid) over many cycles: median, p99, p99.9, max in µs.
    Bench {
        /// Cycles to time (after 1000 untimed warm-up cycles).
        #[arg(long, default_value_t = 20_000,
              value_parser = controller::rt::input::usize_in(1, 10_000_000))]
        cycles: usize,
        /// Pinocchio's timings of the same model (pin_bench output, see
        /// tools/pinocchio/side_by_side.sh): print its summed model update beside ours.
        #[arg(long, value_name = "FILE")]
        pinocchio: Option<std::path::PathBuf>,
        /// Which workload to time: `recorded` (the paper scenario's states), `stress`
        /// (states far outside the contact cones) or `all`.
        #[arg(long, value_enum, default_value_t = Workload::All)]
        set: Workload,
    },
}

/// The bench's workloads (see [`bench`]).
#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum Workload {
    Recorded,
    Stress,
    All,
}

pub fn run(args: ControlArgs) -> Result<()> {
    match args.command {
        ControlCommand::Bench {
            cycles,
            pinocchio,
            set,
        } => {
            let pin = pinocchio
                .as_ref()
                .map(crate::model_cmd::read_pinocchio)
                .transpose()?;
            bench(cycles.max(10), pin.as_deref(), set)
        }
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Pinocchio's algorithms that together do what our model update does (compute_all_terms).
const PINOCCHIO_UPDATE: [&str; 6] = [
    "forwardKinematics(q)",
    "computeJointJacobians(q)",
    "jacobianCenterOfMass(q)",
    "crba(q) LOCAL + symmetrize",
    "nonLinearEffects(q,v)",
    "cholesky::decompose+solve (M given)",
];

/// Pinocchio's summed model update (µs) from its timings, or why not.
fn pinocchio_update(pin: &[(String, f64)]) -> Result<f64> {
    let mut sum = 0.0;
    for name in PINOCCHIO_UPDATE {
        let ns = pin
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, ns)| *ns)
            .ok_or_else(|| anyhow::anyhow!("--pinocchio: no timing for '{name}'"))?;
        sum += ns;
    }
    Ok(sum * 1e-3)
}

fn bench(cycles: usize, pin: Option<&[(String, f64)]>, workload: Workload) -> Result<()> {
    let pin_update = pin.map(pinocchio_update).transpose()?;
    let model = builtin::humanoid(BaseKind::Floating);
    let mut data = Data::new(&model);
    // Two workloads, cycled. Recorded: the states each hierarchy saw in the paper scenario
    // on the floor (4 s, `wbc scenario paper-sec5`: standing, reaching, joint limits
    // engaging). Stress: 64 states, neutral with the knees bent and 0.3 rad/s in every joint, soles moving —
    // contact wrenches far outside their cones in most cycles, the contact step's worst
    // path (scaling, least violation) nearly every cycle.
    let stance = builtin::humanoid_stance(&model);
    let recorded = [PaperOrder::CogFirst, PaperOrder::Shared]
        .map(|o| crate::scenario::recorded_states(&model, o, 4.0));
    let [rec31, rec29] = recorded;
    let (rec31, rec29) = (rec31?, rec29?);
    let mut q0 = configuration::neutral(&model);
    for name in ["l_knee", "r_knee"] {
        let j = model.joint_index(name).expect("built-in joint");
        q0[7 + j] = 0.3;
    }
    let stress: Vec<(Vec<f64>, Vec<f64>)> = (0..64)
        .map(|k| {
            let mut q = q0.clone();
            let mut v = vec![0.0; model.nv];
            for j in 0..model.joint_names.len() {
                q[7 + j] += 0.05 * ((k * 7 + j * 3) as f64).sin();
                v[6 + j] = 0.3 * ((k * 5 + j) as f64).cos();
            }
            (q, v)
        })
        .collect();
    kinematics::forward_kinematics(&model, &mut data, &stance);
    let hand = kinematics::frame_placement(
        &model,
        &data,
        model.frame_id("r_palm").expect("built-in frame"),
    )
    .trans;
    println!(
        "one control cycle (contact step included), built-in humanoid (nv = {}), floating \
         base on both feet, {} cycles per row set",
        model.nv, cycles
    );
    println!(
        "  {:<44} {:>8} {:>8} {:>8} {:>8}   (µs)",
        "", "median", "p99", "p99.9", "max"
    );
    for (set, order, states) in [
        ("recorded", PaperOrder::CogFirst, &rec31),
        ("recorded", PaperOrder::Shared, &rec29),
        ("stress", PaperOrder::CogFirst, &stress),
        ("stress", PaperOrder::Shared, &stress),
    ]
    .into_iter()
    .filter(|(set, _, _)| {
        workload == Workload::All || (workload == Workload::Recorded) == (*set == "recorded")
    }) {
        {
            let order_name = format!("{set}, {order:?}");
            let target = [hand.x + 0.3, hand.y, hand.z - 0.4];
            let mut h = paper_sec5(&model, order)?.hierarchy;
            // As the law runs it: with the torque limits; the recorded states keep the
            // behavior's own target (the one they were recorded with).
            h.limit_to_efforts(&model);
            if set == "stress" {
                if let Some(hand) = h.primitive_mut("hand") {
                    hand.goal.copy_from_slice(&target);
                }
            }
            // The support reduction the hierarchy starts with, timed apart on a twin of its own.
            let mut support = h
                .support
                .as_ref()
                .map(|s| SupportSpace::new(&model, s.frames.clone()));
            let mut update = Vec::with_capacity(cycles);
            let mut torque = Vec::with_capacity(cycles);
            let mut spectra = Vec::with_capacity(cycles);
            let mut reduction = Vec::with_capacity(cycles);
            let mut mix = [0usize; 4];
            let (mut fading, mut handing, mut ties) = (0usize, 0usize, 0usize);
            for i in 0..cycles + 1000 {
                let (q, v) = &states[i % states.len()];
                let t0 = Instant::now();
                dynamics::compute_all_terms(&model, &mut data, q, v);
                let t1 = Instant::now();
                black_box(h.control(&model, &data, q, v));
                let t2 = Instant::now();
                if i >= 1000 {
                    fading += h.reports.iter().map(|r| r.fading).sum::<usize>();
                    handing += h.reports.iter().map(|r| r.handing_over).sum::<usize>();
                    ties += h.reports.iter().map(|r| r.ties).sum::<usize>();
                }
                if let (Some(c), true) = (&h.contact, i >= 1000) {
                    let r = &c.report;
                    mix[if r.infeasible {
                        3
                    } else if r.scaled {
                        2
                    } else if r.internal {
                        1
                    } else {
                        0
                    }] += 1;
                }
                h.spectra();
                let t3 = Instant::now();
                if let Some(s) = support.as_mut() {
                    s.update(&model, &data, v);
                }
                let t4 = Instant::now();
                if i >= 1000 {
                    update.push((t1 - t0).as_secs_f64() * 1e6);
                    torque.push((t2 - t1).as_secs_f64() * 1e6);
                    spectra.push((t3 - t2).as_secs_f64() * 1e6);
                    reduction.push((t4 - t3).as_secs_f64() * 1e6);
                }
            }
            let law: Vec<f64> = torque.iter().zip(&spectra).map(|(a, b)| a + b).collect();
            let to_torque: Vec<f64> = update.iter().zip(&torque).map(|(a, b)| a + b).collect();
            let total: Vec<f64> = update.iter().zip(&law).map(|(a, b)| a + b).collect();
            let mut medians = [0.0; 3];
            for (k, (name, mut x)) in [
                ("model update", update),
                ("hierarchy", law),
                ("  of which: to the torque", torque),
                ("  of which: level spectra", spectra),
                ("  of which: supports (timed apart)", reduction),
                ("whole cycle", total),
                ("state → torque (update + torque)", to_torque),
            ]
            .into_iter()
            .enumerate()
            {
                if x.is_empty() {
                    continue; // no supports: no reduction to time
                }
                x.sort_by(f64::total_cmp);
                println!(
                    "  {:<44} {:>8.1} {:>8.1} {:>8.1} {:>8.1}",
                    format!("{order_name}: {name}"),
                    percentile(&x, 0.5),
                    percentile(&x, 0.99),
                    percentile(&x, 0.999),
                    x[x.len() - 1]
                );
                if k < 3 {
                    medians[k] = percentile(&x, 0.5);
                }
            }
            println!(
                "  {:<44} {:>8.1}× (to the torque: {:.1}×)",
                format!("{order_name}: hierarchy / model update"),
                medians[1] / medians[0],
                medians[2] / medians[0]
            );
            println!(
                "  {order_name}: joint-limit rows fading in or out: {:.2} a cycle, directions \
                 handed over: {:.2} a cycle (each solves the levels below once more), near \
                 ties blended in {:.1} % of cycles (the rows after them solved in both orders)",
                fading as f64 / cycles as f64,
                handing as f64 / cycles as f64,
                100.0 * ties as f64 / cycles as f64
            );
            let pc = |k: usize| 100.0 * mix[k] as f64 / cycles as f64;
            println!(
                "  {order_name}: contact step: inside {:.1} %, internal forces {:.1} %, levels \
             scaled {:.1} %, infeasible {:.1} % of cycles",
                pc(0),
                pc(1),
                pc(2),
                pc(3)
            );
        }
    }
    if let Some(p) = pin_update {
        println!(
            "  Pinocchio's model update (FK + joint Jacobians + COM Jacobian + CRBA + h + \
             Cholesky), median sum: {p:.1} µs"
        );
    }
    Ok(())
}
