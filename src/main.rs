//! `shellflip`: the command line. Parses arguments and calls the library.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Teach a fallen shell-backed quadruped to flip back onto its feet (MuJoCo),
/// and compare DDPG with PID, LQR and energy-pumping control.
#[derive(Parser)]
#[command(name = "shellflip", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the robot's mass, size, joints, actuators and measured rocking period.
    Inspect(shellflip::inspect::Args),
    /// Train a DDPG policy; writes a run directory (config, checkpoint, train.mcap, eval.json).
    Train(shellflip::train::Args),
    /// Evaluate one controller over seeded episodes and print its Table 2 row.
    Eval(shellflip::eval::Args),
    /// Table 2 side by side for several logged runs, from the MCAP files alone.
    Compare(shellflip::compare::Args),
    /// Write a trained actor's weights to an .npz file for the Python scripts.
    Export(shellflip::export::Args),
    /// Offline time-optimal open-loop search (bang-bang switching times) for the nominal start.
    Optimum(shellflip::optimum::Args),
    /// The sweep that tunes the bangbang controller.
    Tune(shellflip::tune::Args),
    /// Measure speed ratios (env vs raw MuJoCo, logging overhead, training throughput).
    Bench(shellflip::bench::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(a) => shellflip::inspect::run(a),
        Command::Train(a) => shellflip::train::run(a),
        Command::Eval(a) => shellflip::eval::run(a),
        Command::Compare(a) => shellflip::compare::run(a),
        Command::Export(a) => shellflip::export::run(a),
        Command::Bench(a) => shellflip::bench::run(a),
        Command::Optimum(a) => shellflip::optimum::run(a),
        Command::Tune(a) => shellflip::tune::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
