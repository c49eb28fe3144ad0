//! `shellflip bench`: speed ratios measured in one run.

use crate::control::swing::{Swing, SwingGains};
use crate::control::{Controller, Factory};
use crate::env::{Env, EnvConfig};
use crate::error::Result;
use crate::eval::{default_threads, evaluate, evaluate_with, Batch, EvalPlan};
use crate::log::{EvalLog, RunInfo};
use crate::robot::Robot;
use crate::sim::{Data, Model};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `shellflip bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: PathBuf,
    /// Physics steps per raw/env measurement.
    #[arg(long, default_value_t = 200_000)]
    pub steps: usize,
    /// Episodes of the eval batch timed with and without logging.
    #[arg(long, default_value_t = 20)]
    pub log_episodes: usize,
    /// Env steps per training-throughput measurement.
    #[arg(long, default_value_t = 5_000)]
    pub train_steps: u64,
    /// Torch threads for the training measurement (default 1, as `train`).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Env steps of each `train` run timed with and without `--live`.
    #[arg(long, default_value_t = 4_000)]
    pub live_steps: u64,
    /// Alternating repetitions of the `--live` measurement (best of each).
    #[arg(long, default_value_t = 3)]
    pub live_reps: usize,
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
    use crate::ddpg::Hyper;
    use std::sync::atomic::AtomicBool;
    let live = crate::log::Live::start(([127, 0, 0, 1], 0).into())?;
    let stop = AtomicBool::new(false);
    let hyper = Hyper {
        steps,
        eval_every: steps.div_ceil(2).max(1),
        eval_episodes: 4,
        ..Hyper::default()
    };
    let scratch = std::env::temp_dir().join(format!("shellflip-bench-live-{}", std::process::id()));
    let (mut plain, mut streamed) = (f64::INFINITY, f64::INFINITY);
    for rep in 0..reps.max(1) {
        for with_live in [false, true] {
            let dir = scratch.join(format!("{rep}-{with_live}"));
            let opts = crate::train::Options {
                stop: &stop,
                stop_after_steps: None,
                verbose: false,
                final_episodes: 4,
                live: with_live.then_some(&live),
            };
            let start = Instant::now();
            crate::train::start(mjcf, &dir, 0, threads, hyper.clone(), &opts)?;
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
    data.reset_keyframe(robot.key_inverted);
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
    env.reset(0)?;
    let substeps = (env.dt() / model.timestep()).round() as usize;
    let start = Instant::now();
    for i in 0..steps / substeps {
        let a = if (i / 50) % 2 == 0 { 0.3 } else { -0.3 };
        env.step(a)?;
    }
    let wrapped = (steps / substeps * substeps) as f64 / start.elapsed().as_secs_f64();
    Ok((raw, wrapped))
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
    let factory: Box<Factory<'_>> =
        Box::new(|| Ok(Box::new(Swing::new(SwingGains::default())) as Box<dyn Controller>));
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

/// Runs `shellflip bench`.
pub fn run(args: Args) -> Result<()> {
    let bad = |what: &str| Err(crate::error::Error::new(what.to_string()));
    if args.steps == 0 || args.steps > 1_000_000_000 || args.train_steps > 1_000_000_000 {
        return bad("--steps must be in 1..=1000000000 and --train-steps at most 1000000000");
    }
    if args.log_episodes == 0 || args.log_episodes > crate::rundir::MAX_EPISODES {
        return bad("--log-episodes must be in 1..=10000");
    }
    crate::rundir::check_threads(args.threads.unwrap_or(1), "--threads")?;
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let (raw, env) = env_vs_raw(&model, &robot, args.steps)?;
    crate::outln!("physics: raw mj_step {raw:.0} steps/s, Env::step {env:.0} physics steps/s, ratio env/raw {:.3}", env / raw)?;

    let mjcf_text = std::fs::read_to_string(&args.mjcf)?;
    let log = bench_logging(
        &model,
        &robot,
        &mjcf_text,
        args.log_episodes,
        3,
        &std::env::temp_dir(),
    )?;
    crate::outln!(
        "logging: eval batch of {} episodes {:.3} s plain, {:.3} s with --log, ratio {:.3}; {:.1} kB per simulated second",
        args.log_episodes,
        log.plain_s,
        log.logged_s,
        log.ratio(),
        log.bytes_per_sim_s() / 1e3
    )?;

    let threads = args.threads.unwrap_or(1);
    let (learning, acting) =
        crate::train::bench_training(&model, &robot, args.train_steps, threads)?;
    crate::outln!(
        "training: {learning:.0} env steps/s with DDPG updates, {acting:.0} acting only ({threads} torch threads), ratio {:.3}",
        learning / acting
    )?;

    let (plain, streamed) =
        train_live_overhead(&args.mjcf, args.live_steps, threads, args.live_reps)?;
    crate::outln!(
        "live: train of {} env steps {plain:.3} s plain, {streamed:.3} s with --live and no client, ratio {:.3} (goal <= 1.05)",
        args.live_steps,
        streamed / plain
    )?;
    Ok(())
}
