//! `shellflip bench`: speed ratios measured in one run ([`crate::bench`]).

use crate::bench;
use crate::error::Result;
use crate::robot::Robot;
use crate::sim::Model;
use std::path::PathBuf;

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

/// Runs `shellflip bench`.
pub fn run(args: Args) -> Result<()> {
    let bad = |what: &str| Err(crate::error::Error::new(what.to_string()));
    if args.steps == 0 || args.steps > 1_000_000_000 || args.train_steps > 1_000_000_000 {
        return bad("--steps must be in 1..=1000000000 and --train-steps at most 1000000000");
    }
    if args.log_episodes == 0 || args.log_episodes > crate::rundir::MAX_EPISODES {
        return bad("--log-episodes must be in 1..=10000");
    }
    crate::rundir::check_threads(args.threads.unwrap_or(1), "threads")?;
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let (raw, env) = bench::env_vs_raw(&model, &robot, args.steps)?;
    crate::outln!("physics: raw mj_step {raw:.0} steps/s, Env::step {env:.0} physics steps/s, ratio env/raw {:.3}", env / raw)?;

    let (nominal, randomized) = bench::randomized_vs_nominal(&model, &robot, args.log_episodes, 3)?;
    crate::outln!(
        "randomized task: {randomized:.0} env steps/s, nominal {nominal:.0} (scripted swing, {} episodes, one thread), ratio {:.3} (goal >= 0.95)",
        args.log_episodes,
        randomized / nominal
    )?;

    let (mixed, kinds) = bench::terrain_rates(&args.mjcf, args.log_episodes, 1)?;
    let each: Vec<String> = kinds
        .iter()
        .map(|(k, r)| format!("{} {r:.0} ({:.3})", k.name(), r / nominal))
        .collect();
    crate::outln!(
        "terrain task: {mixed:.0} env steps/s, ratio to nominal {:.3} (goal >= 0.8); each kind alone: {}",
        mixed / nominal,
        each.join(", ")
    )?;

    let mjcf_text = std::fs::read_to_string(&args.mjcf)?;
    let log = bench::bench_logging(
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
    let (learning, acting) = bench::bench_training(&model, &robot, args.train_steps, threads)?;
    crate::outln!(
        "training: {learning:.0} env steps/s with DDPG updates, {acting:.0} acting only ({threads} torch threads), ratio {:.3}",
        learning / acting
    )?;
    let (nominal, randomized) =
        bench::training_randomized_vs_nominal(&model, &robot, args.train_steps, 2)?;
    crate::outln!(
        "training on the randomized task: {randomized:.0} env steps/s with DDPG updates, nominal {nominal:.0} (best of 2 alternating), ratio {:.3} (goal >= 0.95)",
        randomized / nominal
    )?;

    let (plain, streamed) =
        bench::train_live_overhead(&args.mjcf, args.live_steps, threads, args.live_reps)?;
    crate::outln!(
        "live: train of {} env steps {plain:.3} s plain, {streamed:.3} s with --live and no client, ratio {:.3} (goal <= 1.05)",
        args.live_steps,
        streamed / plain
    )?;
    Ok(())
}
