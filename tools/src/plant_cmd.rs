//! `wbc plant bench`: the cost of one plant step.

use anyhow::Result;
use clap::{Args, Subcommand};
use controller::control::behavior::PaperOrder;
use controller::control::law::Law;
use controller::control::spec::paper_sec5;
use controller::control::WholeBody;
use controller::model::{builtin, BaseKind, Data, Model};
use nalgebra::DVector;
use plant::{GroundArgs, Plant, Supports};
use std::hint::black_box;
use std::time::Instant;

#[derive(Args)]
pub struct PlantArgs {
    #[command(subcommand)]
    command: PlantCommand,
}

#[derive(Subcommand)]
enum PlantCommand {
    /// Time `Plant::step` (1 ms period) on the built-in humanoid standing under the paper's
    /// Eq. 31 law: its torques are recorded in a lockstep run on the floor, then replayed
    /// open loop on the floor and on anchored supports, side by side. Prints median, p99,
    /// max µs per step, substeps per step, Gauss–Seidel sweeps per substep and the
    /// real-time factor; and the recorded lockstep run's cost with the controller.
    Bench {
        /// Plant steps to time per ground (the recording replayed from its start as often
        /// as needed; 200 untimed warm-up steps first).
        #[arg(long, default_value_t = 10_000,
              value_parser = controller::rt::input::usize_in(10, 10_000_000))]
        cycles: usize,
        /// Length of the recorded lockstep run, s (the replay's period).
        #[arg(long, default_value_t = 2.0, value_name = "S",
              value_parser = controller::rt::input::f64_in(0.01, 100.0))]
        seconds: f64,
        /// Time only this ground (default: both, floor and anchored).
        #[arg(long, value_enum)]
        supports: Option<Supports>,
    },
}

pub fn run(args: PlantArgs) -> Result<()> {
    match args.command {
        PlantCommand::Bench {
            cycles,
            seconds,
            supports,
        } => bench(cycles, seconds, supports),
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn plant_on(model: &Model, supports: Supports) -> Result<Plant> {
    let ground = GroundArgs {
        supports,
        ..GroundArgs::default()
    };
    crate::scenario::standing_plant(model, 1e-3, &ground)
}

/// The Eq. 31 law's torques of a lockstep run on the floor, and the run's time per cycle
/// (controller, plant) in µs.
fn record(model: &Model, seconds: f64) -> Result<(Vec<Vec<f64>>, f64, f64)> {
    let dt = 1e-3;
    let mut law = WholeBody::new(model, paper_sec5(model, PaperOrder::CogFirst)?, dt);
    let mut plant = plant_on(model, Supports::Floor)?;
    let mut data = Data::new(model);
    let mut tau = vec![0.0; model.joint_names.len()];
    let mut out = Vec::new();
    let (mut t_law, mut t_plant) = (0.0, 0.0);
    let n = (seconds / dt).round() as usize;
    for _ in 0..n {
        let t0 = Instant::now();
        let q = DVector::from_column_slice(plant.measured_q());
        let v = DVector::from_column_slice(plant.measured_v());
        law.update(model, &mut data, &q, &v, &mut tau)?;
        let t1 = Instant::now();
        plant.step(&tau)?;
        let t2 = Instant::now();
        t_law += (t1 - t0).as_secs_f64();
        t_plant += (t2 - t1).as_secs_f64();
        out.push(tau.clone());
    }
    anyhow::ensure!(!plant.fallen(), "the Eq. 31 law fell in the recorded run");
    Ok((out, 1e6 * t_law / n as f64, 1e6 * t_plant / n as f64))
}

fn bench(cycles: usize, seconds: f64, only: Option<Supports>) -> Result<()> {
    let model = builtin::humanoid(BaseKind::Floating);
    let (torques, law_us, plant_us) = record(&model, seconds)?;
    let dt_us = 1e3;
    println!(
        "plant step (dt 1 ms), built-in humanoid (nv = {}) standing, replaying {} cycles of \
         the Eq. 31 law's torques, {} timed steps per ground",
        model.nv,
        torques.len(),
        cycles
    );
    println!(
        "  {:<9} {:>8} {:>8} {:>8} {:>8}  {:>8}  {:>16}  {:>9}",
        "ground", "median", "p99", "max", "mean", "substeps", "sweeps/substep", "realtime"
    );
    println!(
        "  {:<9} {:>8} {:>8} {:>8} {:>8}  {:>8}  {:>16}  {:>9}",
        "", "µs", "µs", "µs", "µs", "", "med / mean / max", "× (mean)"
    );
    let grounds = match only {
        Some(s) => vec![s],
        None => vec![Supports::Floor, Supports::Anchored],
    };
    for ground in grounds {
        let mut plant = plant_on(&model, ground)?;
        let (q0, v0) = (plant.q().to_vec(), plant.v().to_vec());
        let mut times = Vec::with_capacity(cycles);
        let mut sweeps = Vec::with_capacity(cycles);
        let mut k = 0;
        for i in 0..cycles + 200 {
            if k == torques.len() {
                plant.reset(&q0, &v0)?;
                k = 0;
            }
            let t0 = Instant::now();
            plant.step(black_box(&torques[k]))?;
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            if i >= 200 {
                times.push(dt);
                sweeps.push(plant.floor_sweeps());
            }
            k += 1;
        }
        let mean = times.iter().sum::<f64>() / times.len() as f64;
        let mean_sweeps = sweeps.iter().sum::<usize>() as f64 / sweeps.len() as f64;
        times.sort_by(f64::total_cmp);
        sweeps.sort_unstable();
        println!(
            "  {:<9} {:>8.1} {:>8.1} {:>8.1} {:>8.1}  {:>8}  {:>16}  {:>9.1}",
            plant.ground_name(),
            percentile(&times, 0.5),
            percentile(&times, 0.99),
            times[times.len() - 1],
            mean,
            plant.config().substeps,
            format!(
                "{} / {:.1} / {}",
                sweeps[sweeps.len() / 2],
                mean_sweeps,
                sweeps[sweeps.len() - 1]
            ),
            dt_us / mean
        );
    }
    println!(
        "lockstep recording on the floor (controller + plant, {} cycles): controller {:.1} µs, \
         plant {:.1} µs per cycle, {:.1}× real time",
        torques.len(),
        law_us,
        plant_us,
        dt_us / (law_us + plant_us)
    );
    Ok(())
}
