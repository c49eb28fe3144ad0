//! `shellflip tune`: the sweep that tuned `bangbang` ([`crate::tune`]).

use crate::control::tuning::Tuning;
use crate::env::EnvConfig;
use crate::error::{Error, Result};
use crate::eval::{default_threads, Batch};
use crate::robot::Robot;
use crate::rundir::{check_threads, MAX_EPISODES};
use crate::sim::Model;
use crate::tune::{sweep, Grid};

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
    /// Kick angles to try (rad, comma-separated; default: 0.3, 0.4, 0.5, 0.6,
    /// 0.8 on robot.xml, scaled by the model's edge angle).
    #[arg(long, value_delimiter = ',')]
    pub kick_at: Vec<f64>,
    /// Debounce times of the roll-rate sign to try (s; default: 0.2, 0.3, 0.4
    /// on robot.xml, scaled by the model's rocking period).
    #[arg(long, value_delimiter = ',')]
    pub min_switch: Vec<f64>,
    /// Fold holds to try (s; default: 0, 0.1, 0.3 on robot.xml, scaled by the
    /// rocking period).
    #[arg(long, value_delimiter = ',')]
    pub fold_hold: Vec<f64>,
    /// Push-up rates to try (fraction of the fold undone per second; default:
    /// 1, 1.5, 2 on robot.xml, scaled by the rocking frequency).
    #[arg(long, value_delimiter = ',')]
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
    let threads = args.threads.unwrap_or_else(default_threads);
    // The sweep's own checks, fields named as the flags.
    let named = |e: crate::error::Error| {
        e.rename_settings(|s| match s {
            "min_switch_s" => "--min-switch".to_string(),
            "fold_hold_s" => "--fold-hold".to_string(),
            other => super::flags::flag(other),
        })
    };
    if !(1..=MAX_EPISODES).contains(&args.episodes) {
        return Err(Error::new(format!(
            "--episodes must be in 1..={MAX_EPISODES}, got {}",
            args.episodes
        )));
    }
    check_threads(threads, "threads").map_err(named)?;
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    // A list not given is robot.xml's grid scaled to this model.
    let tuned = Grid::tuned(&Tuning::measure(&model, &robot)?);
    let or = |given: Vec<f64>, tuned: Vec<f64>| if given.is_empty() { tuned } else { given };
    let grid = Grid {
        kick_at: or(args.kick_at, tuned.kick_at),
        min_switch_s: or(args.min_switch, tuned.min_switch_s),
        fold_hold_s: or(args.fold_hold, tuned.fold_hold_s),
        push_rate: or(args.push_rate, tuned.push_rate),
    };
    grid.validate().map_err(named)?;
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
