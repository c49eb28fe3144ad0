//! The command layer: each command's flags (`Args`) and what it runs. The
//! library below never imports this module and never names a flag: it
//! refuses a value by naming its field ([`crate::error::ErrorKind::Invalid`]),
//! and this layer names the flag the user typed instead ([`flags::flag`]; the
//! commands whose flags are not their fields' names rename first, as
//! `eval` does for the MPC planner's `--mpc-*`).

pub mod bench;
pub mod compare;
pub mod eval;
pub mod export;
pub mod flags;
pub mod inspect;
pub mod optimum;
pub mod render;
pub mod train;
pub mod tune;
pub mod video;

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

// Parsed once per process: the size of the largest variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Print the robot's mass, size, joints, actuators and measured rocking period.
    Inspect(inspect::Args),
    /// Train a DDPG policy; writes a run directory (config, checkpoint, train.mcap, eval.json).
    Train(train::Args),
    /// Evaluate one controller over seeded episodes and print its Table 2 row.
    Eval(eval::Args),
    /// Table 2 side by side for several logged runs, from the MCAP files alone.
    Compare(compare::Args),
    /// Write a trained actor's weights to an .npz file for the Python scripts.
    Export(export::Args),
    /// Offline time-optimal open-loop search (bang-bang switching times) for the nominal start.
    Optimum(optimum::Args),
    /// The sweep that tunes the bangbang controller.
    Tune(tune::Args),
    /// Measure speed ratios (env vs raw MuJoCo, logging overhead, training throughput).
    Bench(bench::Args),
    /// Render a video (MP4 or GIF) of logged episodes side by side, or of a controller's run.
    Render(video::Args),
}

/// The command tree as clap holds it — every command, its flags and their
/// value parsers — for the tests that walk it (`tests/adversarial.rs`).
pub fn command() -> clap::Command {
    Cli::command()
}

/// Parses the command line, runs the command, and turns its outcome into the
/// exit code: 0, 2 with one `error: …` line, 141 on a closed stdout pipe.
pub fn main() -> ExitCode {
    let matches = match Cli::command().try_get_matches() {
        Ok(m) => m,
        Err(e) => return clap_error(e),
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => return clap_error(e),
    };
    let result = match cli.command {
        Command::Inspect(a) => inspect::run(a),
        Command::Train(mut a) => {
            if let Some(("train", m)) = matches.subcommand() {
                a.given = train::given_flags(m, &a);
            }
            train::run(a)
        }
        Command::Eval(a) => eval::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Export(a) => export::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Optimum(a) => optimum::run(a),
        Command::Tune(a) => tune::run(a),
        Command::Render(a) => video::run(a),
    };
    match result.map_err(flags::in_flags) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout went away (`| head`): stop quietly, as other tools do.
        Err(e) if e.kind() == crate::error::ErrorKind::BrokenPipe => ExitCode::from(141),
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
