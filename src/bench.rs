//! `shellflip bench`: speed ratios measured in one run.

use crate::env::{Env, EnvConfig};
use crate::error::Result;
use crate::robot::Robot;
use crate::sim::{Data, Model};
use std::path::PathBuf;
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
    let log = crate::log::bench_logging(
        &model,
        &robot,
        &mjcf_text,
        "swing",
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
    Ok(())
}
