//! `wbc`: the user-facing command of the whole-body controller.

mod control_cmd;
mod ctl;
mod demo;
mod hgrm;
mod latency;
mod model_cmd;
mod plant_cmd;
mod plot;
mod plot_cmd;
mod record;
mod scenario;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "wbc",
    version,
    about = "Whole-body controller tools (Sentis & Khatib's prioritized control)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The main job: plant and controller as separate processes at 1 kHz on the built-in
    /// humanoid, the right hand driven along a path, a live status line, plots at the end.
    Demo(demo::DemoArgs),
    /// Inspect a robot model, print its dynamics as JSON, or benchmark its algorithms.
    Model(model_cmd::ModelArgs),
    /// Benchmark the control law.
    Control(control_cmd::ControlArgs),
    /// Benchmark the plant (the simulator's step, floor and anchored).
    Plant(plant_cmd::PlantArgs),
    /// Run a scripted experiment in lockstep with the plant (the paper's Section 5).
    Scenario(scenario::ScenarioArgs),
    /// Measure loop latency and jitter side by side with the iceoryx2 and OS floors.
    Latency(latency::LatencyArgs),
    /// Talk to a running controller: set goals or gains, enable, disable, move primitives,
    /// load a behavior, show the hierarchy with each level's feasibility.
    Ctl(ctl::CtlArgs),
    /// Record state, command and diagnostics of a running loop as CSV.
    Record(record::RecordArgs),
    /// Turn a recording into PNG plots and a stick-figure filmstrip.
    Plot(plot_cmd::PlotArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Model(args) => model_cmd::run(args),
        Command::Control(args) => control_cmd::run(args),
        Command::Plant(args) => plant_cmd::run(args),
        Command::Latency(args) => latency::run(args),
        Command::Scenario(args) => scenario::run(args),
        Command::Ctl(args) => ctl::run(args),
        Command::Record(args) => record::run(args),
        Command::Plot(args) => plot_cmd::run(args),
    };
    if let Err(e) = result {
        eprintln!("wbc: error: {e:#}");
        std::process::exit(1);
    }
}
