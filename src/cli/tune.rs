//! `shellflip tune`: the sweep that tuned `bangbang` ([`crate::tune`]).

use crate::env::EnvConfig;
use crate::error::{Error, Result};
use crate::eval::{default_threads, Batch};
use crate::robot::Robot;
use crate::rundir::{check_threads, MAX_EPISODES};
use crate::sim::Model;
use crate::tune::{sweep, Grid, FOLD_HOLD_S, KICK_AT, MIN_SWITCH_S, PUSH_RATE};

/// Arguments of `shellflip tune`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: std::path::PathBuf,
    /// Seeded episodes per point of the grid.
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Seed of the batch (the same starts for every point).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Kick angles to try (rad, comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = KICK_AT)]
    pub kick_at: Vec<f64>,
    /// Debounce times of the roll-rate sign to try (s).
    #[arg(long, value_delimiter = ',', default_values_t = MIN_SWITCH_S)]
    pub min_switch: Vec<f64>,
    /// Fold holds to try (s).
    #[arg(long, value_delimiter = ',', default_values_t = FOLD_HOLD_S)]
    pub fold_hold: Vec<f64>,
    /// Push-up rates to try (fraction of the fold undone per second).
    #[arg(long, value_delimiter = ',', default_values_t = PUSH_RATE)]
    pub push_rate: Vec<f64>,
    /// Rows of the ranking to print.
    #[arg(long, default_value_t = 10)]
    pub top: usize,
    /// Print every point as JSON instead.
    #[arg(long)]
    pub json: bool,
}

/// Runs `shellflip tune`.
pub fn run(args: Args) -> Result<()> {
    let grid = Grid {
        kick_at: args.kick_at,
        min_switch_s: args.min_switch,
        fold_hold_s: args.fold_hold,
        push_rate: args.push_rate,
    };
    let threads = args.threads.unwrap_or_else(default_threads);
    // The sweep's own checks, before the model is loaded; fields named as the flags.
    let named = |e: crate::error::Error| {
        e.rename_settings(|s| match s {
            "min_switch_s" => "--min-switch".to_string(),
            "fold_hold_s" => "--fold-hold".to_string(),
            other => super::flags::flag(other),
        })
    };
    grid.validate().map_err(named)?;
    if !(1..=MAX_EPISODES).contains(&args.episodes) {
        return Err(Error::new(format!(
            "--episodes must be in 1..={MAX_EPISODES}, got {}",
            args.episodes
        )));
    }
    check_threads(threads, "threads").map_err(named)?;
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg: EnvConfig::default(),
        threads,
        record_poses: false,
    };
    let points = sweep(&batch, &grid, args.seed, args.episodes).map_err(named)?;
    if args.json {
        return crate::outln!("{}", serde_json::to_string(&points)?);
    }
    crate::outln!(
        "{} points × {} episodes (seed {}), best first:",
        points.len(),
        args.episodes,
        args.seed
    )?;
    crate::outln!("kick_at  min_switch  fold_hold  push_rate  success  median    periods")?;
    for p in points.iter().take(args.top) {
        crate::outln!(
            "{:<9.2}{:<12.2}{:<11.2}{:<11.2}{:<9.2}{:<10}{}",
            p.kick_at,
            p.min_switch_s,
            p.fold_hold_s,
            p.push_rate,
            p.success_rate,
            p.median_s.map_or("-".into(), |m| format!("{m:.2} s")),
            p.swing_periods.map_or("-".into(), |m| format!("{m:.1}")),
        )?;
    }
    Ok(())
}
