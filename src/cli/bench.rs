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

/// Least physics steps of the raw/env measurement: a few whole control steps.
const MIN_STEPS: usize = 1_000;
/// Most steps of any measurement.
const MAX_STEPS: u64 = 1_000_000_000;
/// Most repetitions of the `--live` measurement.
const MAX_LIVE_REPS: usize = 100;

/// Every count checked before any measurement, each refusal naming its own
/// flag: no measurement runs on zero steps (a rate of 0 or NaN).
fn check(args: &Args) -> Result<()> {
    use crate::error::Error;
    if !(MIN_STEPS..=MAX_STEPS as usize).contains(&args.steps) {
        return Err(Error::new(format!(
            "--steps must be in {MIN_STEPS}..={MAX_STEPS}, got {}",
            args.steps
        )));
    }
    if !(1..=MAX_STEPS).contains(&args.train_steps) {
        return Err(Error::new(format!(
            "--train-steps must be in 1..={MAX_STEPS}, got {}",
            args.train_steps
        )));
    }
    if !(1..=crate::rundir::MAX_EPISODES).contains(&args.log_episodes) {
        return Err(Error::new(format!(
            "--log-episodes must be in 1..={}, got {}",
            crate::rundir::MAX_EPISODES,
            args.log_episodes
        )));
    }
    if !(1..=MAX_LIVE_REPS).contains(&args.live_reps) {
        return Err(Error::new(format!(
            "--live-reps must be in 1..={MAX_LIVE_REPS}, got {}",
            args.live_reps
        )));
    }
    if args.live_steps == 0 {
        return Err(Error::new("--live-steps must be at least 1, got 0"));
    }
    // The `--live` runs are `train` runs: their schedule's own check, with
    // its `steps` named as this command's flag.
    bench::live_schedule(args.live_steps)
        .validate(&crate::ddpg::Hyper::default())
        .map_err(|e| {
            e.rename_settings(|s| match s {
                "steps" => "--live-steps".to_string(),
                other => super::flags::flag(other),
            })
        })?;
    crate::rundir::check_threads(args.threads.unwrap_or(1), "threads")
}

/// Runs `shellflip bench`.
pub fn run(args: Args) -> Result<()> {
    check(&args)?;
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

    let mjcf_text = crate::files::read_text(&args.mjcf, "the model", crate::files::MAX_MJCF_BYTES)?;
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
