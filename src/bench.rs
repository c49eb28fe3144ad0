//! `shellflip bench`: speed ratios measured in one run.

use crate::control::swing::{Swing, SwingGains};
use crate::control::tuning::Tuning;
use crate::control::{Controller, Factory};
use crate::env::{Env, EnvConfig, Start, Task};
use crate::error::Result;
use crate::eval::{default_threads, evaluate, evaluate_with, Batch, EvalPlan};
use crate::log::{EvalLog, RunInfo};
use crate::robot::Robot;
use crate::sim::{Data, Model};
use std::path::Path;
use std::time::Instant;

/// The schedule of [`train_live_overhead`]'s runs of `steps` env steps (one
/// validation each), for callers to check before any measurement.
pub fn live_schedule(steps: u64) -> crate::train::Schedule {
    crate::train::Schedule {
        steps,
        eval_every: steps.div_ceil(2).max(1),
        eval_episodes: 4,
        ..crate::train::Schedule::default()
    }
}

/// Wall times (s) of the same short `train` run without and with `--live`
/// (a server on a free loopback port, no client), best of `reps` alternating
/// repetitions; each run has one validation, so its rollouts are logged too.
pub fn train_live_overhead(
    mjcf: &std::path::Path,
    steps: u64,
    threads: usize,
    reps: usize,
) -> Result<(f64, f64)> {
    use std::sync::atomic::AtomicBool;
    let live = crate::log::Live::start(([127, 0, 0, 1], 0).into())?;
    let stop = AtomicBool::new(false);
    let schedule = live_schedule(steps);
    let scratch = std::env::temp_dir().join(format!("shellflip-bench-live-{}", std::process::id()));
    let (mut plain, mut streamed) = (f64::INFINITY, f64::INFINITY);
    for rep in 0..reps.max(1) {
        for with_live in [false, true] {
            let dir = scratch.join(format!("{rep}-{with_live}"));
            let opts = crate::train::Options {
                stop: &stop,
                stop_after_steps: None,
                report: None,
                final_episodes: 4,
                live: with_live.then_some(&live),
            };
            let start = Instant::now();
            let hyper = crate::ddpg::Hyper::default();
            crate::train::start(mjcf, &dir, 0, threads, hyper, schedule.clone(), &opts)?;
            let s = start.elapsed().as_secs_f64();
            if with_live {
                streamed = streamed.min(s);
            } else {
                plain = plain.min(s);
            }
        }
    }
    std::fs::remove_dir_all(&scratch)?;
    Ok((plain, streamed))
}

/// Raw `mj_step` loop vs `Env::step` at the same physics rate; returns
/// (raw physics steps/s, env physics steps/s).
pub fn env_vs_raw(model: &Model, robot: &Robot, steps: usize) -> Result<(f64, f64)> {
    let mut data = Data::new(model)?;
    data.reset_keyframe(robot.key_inverted)?;
    let start = Instant::now();
    for i in 0..steps {
        let a = if (i / 500) % 2 == 0 { 0.3 } else { -0.3 };
        for &act in &robot.hip_act {
            data.ctrl_mut()[act] = a * robot.hip_target_max;
        }
        data.step()?;
    }
    let raw = steps as f64 / start.elapsed().as_secs_f64();

    let cfg = EnvConfig {
        time_limit_s: f64::INFINITY,
        ..EnvConfig::default()
    };
    let mut env = Env::new(model, robot, cfg)?;
    env.reset(Start::Seed(0))?;
    let substeps = (env.dt() / model.timestep()).round() as usize;
    let start = Instant::now();
    for i in 0..steps / substeps {
        let a = if (i / 50) % 2 == 0 { 0.3 } else { -0.3 };
        env.step(a)?;
    }
    let wrapped = (steps / substeps * substeps) as f64 / start.elapsed().as_secs_f64();
    Ok((raw, wrapped))
}

/// Env steps per wall second of the scripted swing over `episodes` whole
/// episodes (resets, settling and per-episode model copies included), on the
/// nominal task and on the randomized one, one thread, best of `reps`
/// alternating repetitions; returns (nominal, randomized).
pub fn randomized_vs_nominal(
    model: &Model,
    robot: &Robot,
    episodes: usize,
    reps: usize,
) -> Result<(f64, f64)> {
    let mut best = [0.0f64; 2];
    for _ in 0..reps.max(1) {
        for (k, task) in [Task::Nominal, Task::Randomized].into_iter().enumerate() {
            best[k] = best[k].max(swing_rate(model, robot, task.config(), episodes, 1)?);
        }
    }
    Ok((best[0], best[1]))
}

/// Env steps per wall second of the scripted swing over `episodes` whole
/// episodes of `cfg` on `model` (resets, settling, model copies and the
/// episode's ground included), one thread, best of `reps` repetitions.
pub fn swing_rate(
    model: &Model,
    robot: &Robot,
    cfg: crate::env::EnvConfig,
    episodes: usize,
    reps: usize,
) -> Result<f64> {
    let mut best = 0.0f64;
    let gains = SwingGains::tuned(&Tuning::measure(model, robot)?);
    for _ in 0..reps.max(1) {
        let mut env = Env::new(model, robot, cfg)?;
        let mut ctrl = Swing::new(gains);
        let start = Instant::now();
        let mut steps = 0usize;
        for i in 0..episodes {
            let trace = crate::rollout::run_episode(
                &mut env,
                &mut ctrl,
                i,
                crate::eval::episode_seed(0, i),
            )?;
            steps += trace.samples.len();
        }
        best = best.max(steps as f64 / start.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// [`swing_rate`] on the terrain task (the terrain model of `mjcf`): on its
/// mix of grounds, then on each kind alone.
pub fn terrain_rates(
    mjcf: &std::path::Path,
    episodes: usize,
    reps: usize,
) -> Result<(f64, Vec<(crate::env::terrain::Kind, f64)>)> {
    use crate::env::terrain::{self, Kind, KindWeights, Terrain};
    let cfg = Task::Terrain.config();
    let model = terrain::task_model(mjcf, &cfg)?;
    let robot = Robot::new(&model)?;
    let mixed = swing_rate(&model, &robot, cfg, episodes, reps)?;
    let mut kinds = Vec::new();
    for kind in Kind::ALL {
        let w = |k: Kind| if k == kind { 1.0 } else { 0.0 };
        let only = Terrain {
            kinds: KindWeights {
                rough: w(Kind::Rough),
                stones: w(Kind::Stones),
                stairs: w(Kind::Stairs),
                slope: w(Kind::Slope),
            },
            ..cfg.terrain.unwrap_or_default()
        };
        let cfg = crate::env::EnvConfig {
            terrain: Some(only),
            ..cfg
        };
        kinds.push((kind, swing_rate(&model, &robot, cfg, episodes, reps)?));
    }
    Ok((mixed, kinds))
}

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

/// Times `episodes` episodes of the scripted swing (seed 0, no push) `reps`
/// times each way, alternating, with the log written to `dir/bench.mcap`
/// (removed after).
pub fn bench_logging(
    model: &Model,
    robot: &Robot,
    mjcf_text: &str,
    episodes: usize,
    reps: usize,
    dir: &Path,
) -> Result<LoggingBench> {
    let controller = "swing";
    let gains = SwingGains::tuned(&Tuning::measure(model, robot)?);
    let factory: Box<Factory<'_>> =
        Box::new(move || Ok(Box::new(Swing::new(gains)) as Box<dyn Controller>));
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

/// Training throughput on `model` with `threads` torch threads (set
/// globally, as `train` does): env steps/s of DDPG with the default
/// hyperparameters' updates and without any (acting through the actor with
/// noise and storing transitions only), each over `steps` env steps of the
/// nominal task.
pub fn bench_training(
    model: &Model,
    robot: &Robot,
    steps: u64,
    threads: usize,
) -> Result<(f64, f64)> {
    crate::rundir::check_threads(threads, "threads")?;
    tch::set_num_threads(threads as i32);
    let measure =
        |update_every: u64| training_rate(model, robot, Task::Nominal, steps, update_every);
    let with = measure(crate::ddpg::Hyper::default().update_every)?;
    let without = measure(u64::MAX)?;
    Ok((with, without))
}

/// Training throughput (env steps/s of DDPG with the default updates, over
/// `steps` env steps, on the torch threads already set) on the nominal task
/// and on the randomized one, best of `reps` alternating repetitions; returns
/// (nominal, randomized). Resets, falls settling and per-episode model
/// changes are included, as in `train --task randomized`.
pub fn training_randomized_vs_nominal(
    model: &Model,
    robot: &Robot,
    steps: u64,
    reps: usize,
) -> Result<(f64, f64)> {
    let update_every = crate::ddpg::Hyper::default().update_every;
    let mut best = [0.0f64; 2];
    for _ in 0..reps.max(1) {
        for (k, task) in [Task::Nominal, Task::Randomized].into_iter().enumerate() {
            best[k] = best[k].max(training_rate(model, robot, task, steps, update_every)?);
        }
    }
    Ok((best[0], best[1]))
}

/// Env steps per wall second of a fresh DDPG agent (no warm-up, an update
/// every `update_every` env steps; `u64::MAX`: none) training for `steps` env
/// steps on `task`, from seeded resets.
fn training_rate(
    model: &Model,
    robot: &Robot,
    task: Task,
    steps: u64,
    update_every: u64,
) -> Result<f64> {
    let hyper = crate::ddpg::Hyper {
        warmup_steps: 0,
        update_every,
        ..crate::ddpg::Hyper::default()
    };
    let mut agent = crate::ddpg::Agent::new(hyper, crate::ddpg::Dims::SWING, 0)?;
    let mut env = Env::new(model, robot, task.config())?;
    let mut seed = 0;
    let start = Instant::now();
    while agent.counters.env_steps < steps {
        seed += 1;
        agent.episode(&mut env, |e| Ok(e.reset(Start::Seed(seed))?))?;
    }
    Ok(agent.counters.env_steps as f64 / start.elapsed().as_secs_f64().max(1e-9))
}
