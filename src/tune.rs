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

/// The grid of the sweep.
pub const KICK_AT: [f64; 5] = [0.2, 0.25, 0.3, 0.4, 0.6];
pub const MIN_SWITCH_S: [f64; 3] = [0.2, 0.3, 0.4];
pub const FOLD_HOLD_S: [f64; 3] = [0.0, 0.1, 0.2];
pub const PUSH_RATE: [f64; 4] = [0.5, 0.75, 1.0, 1.5];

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
pub fn sweep(batch: &Batch<'_>, seed: u64, episodes: usize) -> Result<Vec<Point>> {
    let mut points = Vec::new();
    for kick_at in KICK_AT {
        for min_switch_s in MIN_SWITCH_S {
            for fold_hold_s in FOLD_HOLD_S {
                for push_rate in PUSH_RATE {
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
    let points = sweep(&batch, args.seed, args.episodes)?;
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
