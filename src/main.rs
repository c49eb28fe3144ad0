//! `shellflip`: the command line. Parses arguments and calls the library.

#![deny(unsafe_code)]

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::io::Write;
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
    let matches = match Cli::command().try_get_matches() {
        Ok(m) => m,
        Err(e) => return clap_error(e),
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => return clap_error(e),
    };
    let result = match cli.command {
        Command::Inspect(a) => shellflip::inspect::run(a),
        Command::Train(mut a) => {
            if let Some(("train", m)) = matches.subcommand() {
                a.given = given_flags(m, &a);
            }
            shellflip::train::run(a)
        }
        Command::Eval(a) => shellflip::eval::run(a),
        Command::Compare(a) => shellflip::compare::run(a),
        Command::Export(a) => shellflip::export::run(a),
        Command::Bench(a) => shellflip::bench::run(a),
        Command::Optimum(a) => shellflip::optimum::run(a),
        Command::Tune(a) => shellflip::tune::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout went away (`| head`): stop quietly, as other tools do.
        Err(e) if e.is_broken_pipe() => ExitCode::from(141),
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            ExitCode::from(2)
        }
    }
}

/// Prints a command-line error on one line (help and version as clap prints
/// them) and returns its exit code: 2 for errors.
fn clap_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
        let _ = e.print();
        return ExitCode::SUCCESS;
    }
    let text = e.render().to_string();
    // Drop the usage block clap appends; keep the message and its tip.
    let text = text.split("\nUsage:").next().unwrap_or(&text);
    let text = text.split("For more information").next().unwrap_or(text);
    let one: Vec<&str> = text.split_whitespace().collect();
    let mut line = one.join(" ");
    line = line.replace(" tip: ", "; tip: ");
    if !line.starts_with("error:") {
        line = format!("error: {line}");
    }
    let _ = writeln!(std::io::stderr(), "{line} (see --help)");
    ExitCode::from(2)
}

/// The `train` flags given on the command line, as (id, value as JSON): what
/// `--resume` checks against the run's config.json.
fn given_flags(
    m: &clap::ArgMatches,
    a: &shellflip::train::Args,
) -> Vec<(String, serde_json::Value)> {
    let hyper = serde_json::to_value(&a.hyper).unwrap_or_default();
    m.ids()
        .filter_map(|id| {
            let id = id.as_str();
            let value = match id {
                "seed" => serde_json::json!(a.seed),
                "threads" => serde_json::json!(a.threads),
                "final_episodes" => serde_json::json!(a.final_episodes),
                other => hyper.get(other)?.clone(),
            };
            let typed = m.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
            typed.then(|| (id.to_string(), value))
        })
        .collect()
}
