//! The documented sweep that tuned `bangbang` (`shellflip tune`).
//!
//! Full-effort pumping in phase with the debounced roll rate and the shared
//! kick/fold/push-up tail; the sweep runs every combination of the kick
//! angle, the debounce, the fold hold and the push-up rate over seeded
//! episodes, and ranks them by success rate, then median adjustment time.

use crate::control::finisher::{FinisherGains, UPRIGHT_AT};
use crate::control::swing::{Swing, SwingGains};
use crate::control::tuning::Tuning;
use crate::control::Controller;
use crate::error::{Error, Result};
use crate::eval::Batch;
use crate::metrics::table2;
use crate::rundir::{check_threads, MAX_EPISODES};

/// The grid that tuned `bangbang` on robot.xml: kick angles (rad), debounce
/// times (s), fold holds (s) and push-up rates (fraction of the fold undone
/// per second). [`Grid::tuned`] scales it to another robot.
const KICK_AT: [f64; 5] = [0.3, 0.4, 0.5, 0.6, 0.8];
const MIN_SWITCH_S: [f64; 3] = [0.2, 0.3, 0.4];
const FOLD_HOLD_S: [f64; 3] = [0.0, 0.1, 0.3];
const PUSH_RATE: [f64; 3] = [1.0, 1.5, 2.0];

/// The values of each gain the sweep combines.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub kick_at: Vec<f64>,
    pub min_switch_s: Vec<f64>,
    pub fold_hold_s: Vec<f64>,
    pub push_rate: Vec<f64>,
}

impl Grid {
    /// robot.xml's grid scaled to the robot measured as `t`: angles with its
    /// edge angle, times with its rocking period ([`Tuning`]).
    pub fn tuned(t: &Tuning) -> Grid {
        Grid {
            kick_at: KICK_AT.map(|x| t.angle(x)).to_vec(),
            min_switch_s: MIN_SWITCH_S.map(|x| t.time(x)).to_vec(),
            fold_hold_s: FOLD_HOLD_S.map(|x| t.time(x)).to_vec(),
            push_rate: PUSH_RATE.map(|x| t.rate(x)).to_vec(),
        }
    }
}

/// Most points (combinations) of one sweep.
pub const MAX_POINTS: usize = 10_000;
/// Largest value of any gain of the grid (rad, s, or per second).
pub const MAX_GAIN: f64 = 100.0;

impl Grid {
    /// Every list non-empty, every value finite, from 0 to [`MAX_GAIN`], and
    /// at most [`MAX_POINTS`] combinations.
    pub fn validate(&self) -> Result<()> {
        let lists: [(&'static str, &[f64]); 4] = [
            ("kick_at", &self.kick_at),
            ("min_switch_s", &self.min_switch_s),
            ("fold_hold_s", &self.fold_hold_s),
            ("push_rate", &self.push_rate),
        ];
        for (name, values) in lists {
            if values.is_empty() || values.iter().any(|v| !(0.0..=MAX_GAIN).contains(v)) {
                return Err(Error::invalid(
                    &[name],
                    format!("`{name}` takes one or more values from 0 to {MAX_GAIN}"),
                ));
            }
        }
        let points = lists
            .iter()
            .try_fold(1usize, |n, (_, v)| n.checked_mul(v.len()))
            .unwrap_or(usize::MAX);
        if points > MAX_POINTS {
            return Err(Error::new(format!(
                "the grid has {points} points; at most {MAX_POINTS} are run"
            )));
        }
        Ok(())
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
    /// The gains of this point (full effort; over the edge at [`UPRIGHT_AT`]).
    pub fn gains(&self) -> SwingGains {
        SwingGains {
            gain: 1.0,
            min_switch_s: self.min_switch_s,
            finisher: FinisherGains {
                kick_at: self.kick_at,
                fold_hold_s: self.fold_hold_s,
                push_rate: self.push_rate,
                upright_at: UPRIGHT_AT,
            },
        }
    }
}

/// Runs the whole grid, `episodes` seeded episodes per point; best first.
pub fn sweep(batch: &Batch<'_>, grid: &Grid, seed: u64, episodes: usize) -> Result<Vec<Point>> {
    grid.validate()?;
    if !(1..=MAX_EPISODES).contains(&episodes) {
        return Err(Error::invalid(
            &["episodes"],
            format!("`episodes` must be in 1..={MAX_EPISODES}, got {episodes}"),
        ));
    }
    check_threads(batch.threads, "threads")?;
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
