//! What logging costs: the same eval batch with and without `--log`, in one run.

use super::{EvalLog, RunInfo};
use crate::env::EnvConfig;
use crate::error::Result;
use crate::eval::{default_threads, evaluate, evaluate_with, Batch, EvalPlan};
use crate::robot::Robot;
use crate::sim::Model;
use std::path::Path;
use std::time::Instant;

/// Timings of one eval batch without and with logging.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggingBench {
    /// Wall time of the batch without logging (s), best of the repetitions.
    pub plain_s: f64,
    /// Wall time of the batch recording poses and writing the MCAP file (s), best of the repetitions.
    pub logged_s: f64,
    /// Size of the MCAP file (bytes).
    pub bytes: u64,
    /// Sim time the file covers (s), summed over episodes.
    pub sim_s: f64,
}

impl LoggingBench {
    /// `logged_s / plain_s`; the goal is ≤ 1.05.
    pub fn ratio(&self) -> f64 {
        self.logged_s / self.plain_s
    }
    /// File size per simulated second (bytes/s).
    pub fn bytes_per_sim_s(&self) -> f64 {
        self.bytes as f64 / self.sim_s
    }
}

/// Times `episodes` episodes of `controller` (seed 0, no push) `reps` times
/// each way, alternating, with the log written to `dir/bench.mcap` (removed after).
pub fn bench_logging(
    model: &Model,
    robot: &Robot,
    mjcf_text: &str,
    controller: &str,
    episodes: usize,
    reps: usize,
    dir: &Path,
) -> Result<LoggingBench> {
    let factory = crate::control::factory(controller, None, model, robot)?;
    let batch = Batch {
        model,
        robot,
        cfg: EnvConfig::default(),
        threads: default_threads(),
        record_poses: false,
    };
    let plan = EvalPlan {
        episodes: episodes.max(1),
        seed: 0,
        push: None,
        tolerance: false,
    };
    let info = RunInfo {
        controller: controller.to_string(),
        seed: plan.seed,
        mjcf_text: mjcf_text.to_string(),
        parameters: serde_json::json!({"controller": controller, "env": batch.cfg, "bench": true}),
    };
    let path = dir.join("bench.mcap");
    let (mut plain_s, mut logged_s, mut sim_s) = (f64::INFINITY, f64::INFINITY, 0.0);
    for _ in 0..reps.max(1) {
        let start = Instant::now();
        evaluate(&batch, controller, factory.as_ref(), &plan)?;
        plain_s = plain_s.min(start.elapsed().as_secs_f64());

        let start = Instant::now();
        let logged = Batch {
            record_poses: true,
            ..batch
        };
        // As `eval --log` does: each episode is written while later ones simulate.
        let mut log = EvalLog::create(Some(&path), None, &info, model, robot.edge_angle)?;
        let (row, traces) =
            evaluate_with(&logged, controller, factory.as_ref(), &plan, &mut |t| {
                log.trace(t)
            })?;
        log.finish(&row)?;
        logged_s = logged_s.min(start.elapsed().as_secs_f64());
        sim_s = traces
            .iter()
            .map(|t| t.events.last().map_or(0.0, |e| e.t()))
            .sum();
    }
    let bytes = std::fs::metadata(&path)?.len();
    std::fs::remove_file(&path)?;
    Ok(LoggingBench {
        plain_s,
        logged_s,
        bytes,
        sim_s,
    })
}
