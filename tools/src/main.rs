//! `wbc`: the user-facing command of the whole-body controller.

mod control_cmd;
mod model_cmd;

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
    /// Inspect a robot model, print its dynamics as JSON, or benchmark its algorithms.
    Model(model_cmd::ModelArgs),
    /// Benchmark the control law.
    Control(control_cmd::ControlArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model(args) => model_cmd::run(args),
        Command::Control(args) => control_cmd::run(args),
    };
    if let Err(e) = result {
        eprintln!("wbc: error: {e:#}");
        std::process::exit(1);
    }
}
