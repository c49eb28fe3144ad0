//! A DDPG training run — progress reports, validation, checkpoints, a stop
//! request at any time (Ctrl-C and SIGTERM, from the command line) and exact
//! resume. What defines a run is its [`Config`] ([`config`]); the run itself
//! is a [`Trainer`] ([`trainer`]: episode, validate, checkpoint), its
//! episodes start where the [`StartSampler`] says ([`starts`]), and its
//! [`progress`] (history, validations and their best [`Score`], restarts)
//! goes into the checkpoint and `validation.json`. The algorithm is in
//! [`crate::ddpg`]; the run directory's files and lock in [`crate::rundir`];
//! the command's flags in `cli::train`.
//!
//! A run stops only at episode boundaries, so a checkpoint never holds half
//! an episode and resuming replays nothing.

use crate::ddpg::{Agent, Dims, Hyper};
use crate::error::{Context, Error, Result};
use crate::log::Live;
use crate::metrics::Table2;
use crate::robot::Robot;
use crate::rundir::{check_threads, RunDir, State, MAX_EPISODES};
use crate::sim::Model;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub mod config;
pub mod progress;
pub mod starts;
pub mod trainer;

pub use crate::rundir::{checkpoint_path, default_run_dir, utc_stamp, CHECKPOINT};
pub use config::{read_config, Config, InitFrom, Schedule};
pub use progress::{Restart, Score, Validation, ValidationFile, SOLVED};
pub use starts::{reference_states, Reference, Start, StartSampler};
pub use trainer::Trainer;

use progress::Progress;
pub use trainer::{final_eval, FINAL_SEED};

/// Episodes of the final evaluation (`eval.json`).
pub const FINAL_EPISODES: usize = 100;

/// How a call to [`start`] or [`resume`] ended.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // one per run
pub enum Outcome {
    /// All steps done; the final evaluation (also in `eval.json`).
    Finished(Table2),
    /// Stopped at an episode boundary and checkpointed; `--resume` continues.
    Interrupted { env_steps: u64 },
}

/// Knobs of a [`start`] or [`resume`] call that do not change the result.
pub struct Options<'a> {
    /// Set (by Ctrl-C) to stop at the next episode boundary.
    pub stop: &'a AtomicBool,
    /// Stop at the first episode boundary at or after this many env steps (tests).
    pub stop_after_steps: Option<u64>,
    /// Where the run reports its progress ([`Event`]; the command line draws
    /// a progress bar and prints the summary); `None`: nowhere.
    pub report: Option<&'a dyn Fn(Event<'_>)>,
    /// Episodes of the final evaluation of a new run ([`FINAL_EPISODES`];
    /// fewer only to keep tests short). Recorded in config.json.
    pub final_episodes: usize,
    /// Stream train.mcap's channels on this server too (`--live`).
    pub live: Option<&'a Live>,
}

/// What a run reports as it goes ([`Options::report`]), in this order:
/// `Started`, then per episode `Episode` with a `Validation` or `Restart`
/// between them when one is made (and `Done` after the validation that
/// stopped it), then `Stopped` or `Trained` (before the final evaluation,
/// whose row the [`Outcome`] holds).
#[derive(Debug, Clone, Copy)]
pub enum Event<'a> {
    /// The run begins (or resumes) at `env_steps` of `steps`.
    Started { env_steps: u64, steps: u64 },
    /// An episode ended at `env_steps`; `status` is the trainer's one-line state.
    Episode { env_steps: u64, status: &'a str },
    /// A validation was made.
    Validation(&'a Validation),
    /// The stopping rule (`Schedule::stop_when_done`) ended the run at
    /// `env_steps` of `steps`: the final evaluation follows.
    Done { env_steps: u64, steps: u64 },
    /// The attempt was given up: restart number `number`.
    Restart { number: u64, restart: &'a Restart },
    /// Stopped at an episode boundary and checkpointed.
    Stopped,
    /// Training ended; what it did in this process.
    Trained(&'a Trained),
}

/// What a run did, reported when its training ends ([`Event::Trained`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Trained {
    /// Episodes, env steps and updates of the whole run.
    pub episodes: u64,
    pub env_steps: u64,
    pub updates: u64,
    /// Wall-clock seconds of this process's training.
    pub wall_s: f64,
    /// Env steps per wall-clock second in this process, learning included.
    pub steps_per_s: f64,
    /// The run directory.
    pub dir: std::path::PathBuf,
    /// Episodes and batch seed of the final evaluation that follows.
    pub final_episodes: usize,
    pub final_seed: u64,
}

/// Starts a new run in `dir` (created, or empty; see [`RunDir::create`]):
/// the learner `hyper` on `schedule`, seeded `seed`, updating on `threads`
/// torch threads.
pub fn start(
    mjcf: &Path,
    dir: &Path,
    seed: u64,
    threads: usize,
    hyper: Hyper,
    schedule: Schedule,
    opts: &Options<'_>,
) -> Result<Outcome> {
    start_from(mjcf, dir, None, seed, threads, hyper, schedule, opts)
}

/// [`start`], with `init_from` the directory of a run whose networks the
/// new run starts from (fine-tuning; [`Agent::init_from`]: its policy, its
/// critics, fresh optimizers, an empty replay and the usual warm-up), else
/// from networks drawn from `seed`. The source is only read, and checked
/// before `dir` is touched; config.json records it ([`InitFrom`]).
#[allow(clippy::too_many_arguments)]
pub fn start_from(
    mjcf: &Path,
    dir: &Path,
    init_from: Option<&Path>,
    seed: u64,
    threads: usize,
    hyper: Hyper,
    schedule: Schedule,
    opts: &Options<'_>,
) -> Result<Outcome> {
    hyper.validate()?;
    schedule.validate(&hyper)?;
    check_threads(threads, "threads")?;
    if opts.final_episodes == 0 || opts.final_episodes > MAX_EPISODES {
        return Err(Error::new(format!(
            "the final evaluation needs 1 to {MAX_EPISODES} episodes"
        )));
    }
    let model = crate::env::terrain::task_model(mjcf, &schedule.task.config())?;
    let text = crate::files::read_text(mjcf, "the model", crate::files::MAX_MJCF_BYTES)?;
    let robot = Robot::new(&model)?;
    let mut config = Config::new(
        mjcf,
        &text,
        seed,
        threads,
        hyper.clone(),
        schedule,
        opts.final_episodes,
        FINAL_SEED,
    );
    shape_with_learners_discount(&mut config);
    config.validate(model.timestep())?;
    tch::set_num_threads(threads as i32);
    let dims = Dims::of(config.env.action);
    let agent = match init_from {
        None => Agent::new(hyper, dims, seed)?,
        Some(source) => {
            let run = std::fs::canonicalize(source).map_err(|_| no_checkpoint(source))?;
            let (agent, checkpoint) = warm_agent(&run, &config)?;
            config.init_from = Some(InitFrom { run, checkpoint });
            agent
        }
    };
    let run = RunDir::create(dir)?;
    write_config(&run, &config)?;
    run_loop(
        &model,
        &robot,
        &text,
        &run,
        &config,
        agent,
        Progress::default(),
        None,
        opts,
    )
}

/// The refusal of a warm start from `source`, a directory without a checkpoint.
fn no_checkpoint(source: &Path) -> Error {
    Error::new(format!(
        "{} holds no checkpoint to start from (no {CHECKPOINT}; a run writes one at its first validation)",
        source.display()
    ))
}

/// The agent of a new run of `config` warm-started from the checkpoint of
/// the run in `source`, and what it started from.
fn warm_agent(source: &Path, config: &Config) -> Result<(Agent, crate::ddpg::WarmSource)> {
    let path = checkpoint_path(source);
    if !path.is_file() {
        return Err(no_checkpoint(source));
    }
    let dims = Dims::of(config.env.action);
    Agent::init_from(&path, config.hyper.clone(), dims, config.seed)
}

/// The agent a run of `config` begins with: drawn from its seed, or
/// warm-started from the checkpoint config.json records, which must be
/// the file it was when the run was made.
fn first_agent(config: &Config) -> Result<Agent> {
    let Some(init) = &config.init_from else {
        return Agent::new(
            config.hyper.clone(),
            Dims::of(config.env.action),
            config.seed,
        );
    };
    let (agent, now) = warm_agent(&init.run, config)?;
    if now.checkpoint_sha256 != init.checkpoint.checkpoint_sha256 {
        return Err(Error::new(format!(
            "{} has changed since this run was made from it (sha256 differs from config.json's `init_from`); start a new run",
            checkpoint_path(&init.run).display()
        )));
    }
    Ok(agent)
}

/// Sets the discount of the reward's potential-based shaping term (both
/// training environments and the validations') to the learner's γ: only with
/// the same γ does the shaping telescope — over one step or n — and leave the
/// best policy unchanged (`docs/model.md`). A resumed run keeps what its
/// config.json recorded.
fn shape_with_learners_discount(config: &mut Config) {
    for env in [&mut config.env, &mut config.env_wide] {
        env.reward.shaping_discount = config.hyper.gamma;
    }
}

/// Writes the run's `config.json`.
fn write_config(run: &RunDir, config: &Config) -> Result<()> {
    run.write(
        crate::rundir::CONFIG,
        serde_json::to_string_pretty(config)?.as_bytes(),
    )
}

/// Continues the run in `dir` from its checkpoint (see [`resume_with`]).
pub fn resume(mjcf: &Path, dir: &Path, opts: &Options<'_>) -> Result<Outcome> {
    resume_with(mjcf, dir, |_| Ok(()), opts)
}

/// Continues the run in `dir` from its checkpoint, or from step 0 when it
/// has none yet. `amend` sees the run's config.json first (under the
/// directory's lock) and may refuse it or raise its `schedule.steps`: a
/// larger training length extends the run exactly as if it had been the
/// original one. The run's settings otherwise stay what config.json says.
pub fn resume_with(
    mjcf: &Path,
    dir: &Path,
    amend: impl FnOnce(&mut Config) -> Result<()>,
    opts: &Options<'_>,
) -> Result<Outcome> {
    let (run, state) = RunDir::open(dir)?;
    let mut config = read_config(run.path())?;
    let model = crate::env::terrain::task_model(mjcf, &config.schedule.task.config())?;
    let text = crate::files::read_text(mjcf, "the model", crate::files::MAX_MJCF_BYTES)?;
    if crate::rundir::sha256_hex(text.as_bytes()) != config.mjcf_sha256 {
        return Err(Error::new(format!(
            "{} is not the model the run in {} was trained on (sha256 differs)",
            mjcf.display(),
            dir.display()
        )));
    }
    let robot = Robot::new(&model)?;
    let steps_before = config.schedule.steps;
    amend(&mut config)?;
    let extended = config.schedule.steps > steps_before;
    let shown = run.config();
    // The values are config.json's: a refusal names its fields as the file
    // spells them, never as flags (`rename_settings` to the plain names).
    config
        .validate(model.timestep())
        .map_err(|e| e.rename_settings(str::to_string).context(shown.display()))?;
    tch::set_num_threads(config.threads as i32);
    let (agent, progress, old_log) = match state {
        State::Configured => (first_agent(&config)?, Progress::default(), None),
        State::Checkpointed => {
            let (agent, extra) = Agent::load(&run.checkpoint(), &config.hyper)?;
            let progress: Progress =
                serde_json::from_value(extra).context("reading the checkpoint's progress")?;
            if let Some(made) = &progress.config {
                if !made.same_run(&config) || made.schedule.steps > config.schedule.steps {
                    return Err(Error::new(format!(
                        "{} was edited after the checkpoint was made (seed, environment or settings differ); restore it or start a new run",
                        shown.display()
                    )));
                }
            }
            let finished = agent.counters.env_steps >= config.schedule.steps && run.eval().exists();
            if finished && !extended {
                return Err(Error::invalid(
                    &["steps"],
                    format!(
                        "the run in {} is finished ({} env steps, {} written): give `steps` above {} to train on",
                        dir.display(),
                        agent.counters.env_steps,
                        crate::rundir::EVAL,
                        config.schedule.steps
                    ),
                ));
            }
            let old_log = richest_log(&run)?;
            // The validation rollouts the checkpoint has seen live only in
            // the log: one deleted, damaged or cut would lose them for good.
            if let Some((seen, _)) = progress.log_rollouts {
                let held = old_log
                    .as_deref()
                    .and_then(|b| crate::log::writer::training_rollouts(b, CONTROLLER))
                    .unwrap_or(0);
                if held < seen {
                    return Err(Error::new(format!(
                        "{} holds {held} of the {seen} validation rollouts the checkpoint has seen (deleted, damaged or cut); resuming would lose them: restore it, or start a new run",
                        run.train_log().display()
                    )));
                }
            }
            (agent, progress, old_log)
        }
    };
    if extended {
        write_config(&run, &config)?;
    }
    // The final evaluation of the shorter run (or of the one the stopping
    // rule ended) no longer describes this one.
    if (extended || progress.done_at.is_some()) && run.eval().exists() {
        std::fs::remove_file(run.eval()).context(format!("removing {}", run.eval().display()))?;
    }
    run_loop(
        &model, &robot, &text, &run, &config, agent, progress, old_log, opts,
    )
}

/// The controller name a training log is written under.
const CONTROLLER: &str = "ddpg";

/// The bytes of the run's earlier training log that hold the most messages:
/// `train.mcap`, or the `.partial` a killed process left (which may be
/// newer). A file that is not a training log (an `eval --log` left in the
/// directory, garbage) is never one of them.
fn richest_log(run: &RunDir) -> Result<Option<Vec<u8>>> {
    let done = run.train_log();
    let partial = crate::log::writer::partial_path(&done);
    let mut best: Option<(usize, Vec<u8>)> = None;
    for path in [done, partial] {
        if !path.exists() {
            continue;
        }
        let bytes = crate::log::reader::read_log_bytes(&path)?;
        if crate::log::writer::training_rollouts(&bytes, CONTROLLER).is_none() {
            continue;
        }
        let n = crate::log::reader::records(&bytes)
            .map_while(|r| r.ok())
            .filter(|r| matches!(r, mcap::records::Record::Message { .. }))
            .count();
        if best.as_ref().is_none_or(|(m, _)| n > *m) {
            best = Some((n, bytes));
        }
    }
    Ok(best.map(|(_, b)| b))
}

/// Trains until `config.schedule.steps` (or until the stopping rule says the
/// run is done), validating and checkpointing on the way, then evaluates the
/// run's policy on the final seeds.
#[allow(clippy::too_many_arguments)]
fn run_loop(
    model: &Model,
    robot: &Robot,
    mjcf_text: &str,
    run: &RunDir,
    config: &Config,
    agent: Agent,
    progress: Progress,
    old_log: Option<Vec<u8>>,
    opts: &Options<'_>,
) -> Result<Outcome> {
    let steps = config.schedule.steps;
    let mut trainer = Trainer::new(
        model,
        robot,
        mjcf_text,
        run,
        config,
        agent,
        progress,
        old_log.as_deref(),
        opts.live,
    )?;
    let report = |e: Event<'_>| {
        if let Some(r) = opts.report {
            r(e)
        }
    };
    report(Event::Started {
        env_steps: trainer.env_steps(),
        steps,
    });
    let started = Instant::now();
    let steps_at_start = trainer.env_steps();

    while trainer.env_steps() < steps {
        let stop_now = opts.stop.load(Ordering::SeqCst)
            || opts
                .stop_after_steps
                .is_some_and(|n| trainer.env_steps() >= n);
        if stop_now {
            let env_steps = trainer.env_steps();
            trainer.stop()?;
            report(Event::Stopped);
            return Ok(Outcome::Interrupted { env_steps });
        }
        let before = trainer.env_steps();
        trainer.episode()?;
        if trainer.validation_due(before) {
            let v = trainer.validate()?;
            report(Event::Validation(&v));
            trainer.checkpoint()?;
            if trainer.done() {
                report(Event::Done {
                    env_steps: trainer.env_steps(),
                    steps,
                });
                break;
            }
        }
        if let Some(r) = trainer.restart_if_stuck(before)? {
            report(Event::Restart {
                number: trainer.agent().counters.restarts,
                restart: &r,
            });
        }
        report(Event::Episode {
            env_steps: trainer.env_steps(),
            status: &trainer.status(),
        });
    }
    let wall = started.elapsed().as_secs_f64();
    let c = trainer.agent().counters;
    report(Event::Trained(&Trained {
        episodes: c.episodes,
        env_steps: c.env_steps,
        updates: c.updates,
        wall_s: wall,
        steps_per_s: (c.env_steps - steps_at_start) as f64 / wall.max(1e-9),
        dir: run.path().to_path_buf(),
        final_episodes: config.final_episodes,
        final_seed: FINAL_SEED,
    }));
    let row = trainer.finish()?;
    Ok(Outcome::Finished(row))
}
