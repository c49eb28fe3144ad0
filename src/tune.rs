//! `shellflip tune`: the documented sweep that tuned `bangbang`.
//!
//! Full-effort pumping in phase with the debounced roll rate and the shared
//! kick/fold/push-up tail; the sweep runs every combination of the kick
//! angle, the debounce, the fold hold and the push-up rate over seeded
//! episodes, and ranks them by success rate, then median adjustment time.

use crate::control::finisher::FinisherGains;
use crate::control::swing::{Swing, SwingGains};
use crate::control::Controller;
use crate::env::EnvConfig;
use crate::error::{Error, Result};
use crate::eval::{default_threads, Batch};
use crate::metrics::table2;
use crate::robot::Robot;
use crate::sim::Model;

/// The default grid of the sweep (`--kick-at`, `--min-switch`, `--fold-hold`, `--push-rate`).
pub const KICK_AT: [f64; 5] = [0.3, 0.4, 0.5, 0.6, 0.8];
pub const MIN_SWITCH_S: [f64; 3] = [0.2, 0.3, 0.4];
pub const FOLD_HOLD_S: [f64; 3] = [0.0, 0.1, 0.3];
pub const PUSH_RATE: [f64; 3] = [1.0, 1.5, 2.0];

/// The values of each gain the sweep combines.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub kick_at: Vec<f64>,
    pub min_switch_s: Vec<f64>,
    pub fold_hold_s: Vec<f64>,
    pub push_rate: Vec<f64>,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            kick_at: KICK_AT.to_vec(),
            min_switch_s: MIN_SWITCH_S.to_vec(),
            fold_hold_s: FOLD_HOLD_S.to_vec(),
            push_rate: PUSH_RATE.to_vec(),
        }
    }
}

/// One point of the sweep and how it did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Point {
    pub kick_at: f64,
    pub min_switch_s: f64,
    pub fold_hold_s: f64,
    pub push_rate: f64,
    pub success_rate: f64,
    /// Median adjustment time (s), if any episode recovered.
    pub median_s: Option<f64>,
    pub swing_periods: Option<f64>,
}

impl Point {
    /// The gains of this point (full effort; the edge threshold is the default's).
    pub fn gains(&self) -> SwingGains {
        SwingGains {
            gain: 1.0,
            min_switch_s: self.min_switch_s,
            finisher: FinisherGains {
                kick_at: self.kick_at,
                fold_hold_s: self.fold_hold_s,
                push_rate: self.push_rate,
                ..FinisherGains::default()
            },
        }
    }
}

/// Runs the whole grid, `episodes` seeded episodes per point; best first.
pub fn sweep(batch: &Batch<'_>, grid: &Grid, seed: u64, episodes: usize) -> Result<Vec<Point>> {
    let mut points = Vec::new();
    for &kick_at in &grid.kick_at {
        for &min_switch_s in &grid.min_switch_s {
            for &fold_hold_s in &grid.fold_hold_s {
                for &push_rate in &grid.push_rate {
                    let mut p = Point {
                        kick_at,
                        min_switch_s,
                        fold_hold_s,
                        push_rate,
                        success_rate: 0.0,
                        median_s: None,
                        swing_periods: None,
                    };
                    let gains = p.gains();
                    let factory = move || {
                        Ok(Box::new(Swing::named("bangbang", gains)) as Box<dyn Controller>)
                    };
                    let traces = batch.run(&factory, seed, episodes, 0)?;
                    let row = table2("bangbang", &traces, None);
                    p.success_rate = row.success_rate;
                    p.median_s = row.adjustment_time_s.map(|s| s.median);
                    p.swing_periods = row.swing_periods.map(|s| s.median);
                    points.push(p);
                }
            }
        }
    }
    points.sort_by(|a, b| {
        b.success_rate.total_cmp(&a.success_rate).then(
            a.median_s
                .unwrap_or(f64::INFINITY)
                .total_cmp(&b.median_s.unwrap_or(f64::INFINITY)),
        )
    });
    Ok(points)
}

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
    if args.episodes == 0 {
        return Err(Error::new("--episodes must be at least 1"));
    }
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg: EnvConfig::default(),
        threads: args.threads.unwrap_or_else(default_threads),
        record_poses: false,
    };
    let grid = Grid {
        kick_at: args.kick_at,
        min_switch_s: args.min_switch,
        fold_hold_s: args.fold_hold,
        push_rate: args.push_rate,
    };
    let bad = |v: &[f64]| v.is_empty() || v.iter().any(|x| !x.is_finite() || *x < 0.0);
    if bad(&grid.kick_at)
        || bad(&grid.min_switch_s)
        || bad(&grid.fold_hold_s)
        || bad(&grid.push_rate)
    {
        return Err(Error::new(
            "--kick-at, --min-switch, --fold-hold and --push-rate take finite values ≥ 0",
        ));
    }
    let points = sweep(&batch, &grid, args.seed, args.episodes)?;
    if args.json {
        println!("{}", serde_json::to_string(&points)?);
        return Ok(());
    }
    println!(
        "{} points × {} episodes (seed {}), best first:",
        points.len(),
        args.episodes,
        args.seed
    );
    println!("kick_at  min_switch  fold_hold  push_rate  success  median    periods");
    for p in points.iter().take(args.top) {
        println!(
            "{:<9.2}{:<12.2}{:<11.2}{:<11.2}{:<9.2}{:<10}{}",
            p.kick_at,
            p.min_switch_s,
            p.fold_hold_s,
            p.push_rate,
            p.success_rate,
            p.median_s.map_or("-".into(), |m| format!("{m:.2} s")),
            p.swing_periods.map_or("-".into(), |m| format!("{m:.1}")),
        );
    }
    Ok(())
}
