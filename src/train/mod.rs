//! A DDPG training run — progress bar, validation, checkpoints, a stop
//! request at any time (Ctrl-C and SIGTERM, from the command line) and exact
//! resume. What defines a run is its [`Config`] ([`config`]); the algorithm
//! is in [`crate::ddpg`]; the run directory's files and lock in
//! [`crate::rundir`]; the command's flags in `cli::train`.
//!
//! A run stops only at episode boundaries, so a checkpoint never holds half
//! an episode and resuming replays nothing.

use crate::control::Controller;
use crate::control::Factory;
use crate::ddpg::{Agent, Counters, Ddpg, Hyper, Policy};
use crate::env::{Env, Snapshot};
use crate::error::{Context, Error, Result};
use crate::eval::{Batch, EvalPlan};
use crate::log::{Live, RunInfo, TrainEpisode, TrainLog};
use crate::metrics::Table2;
use crate::robot::Robot;
use crate::rundir::{check_threads, RunDir, State, MAX_EPISODES};
use crate::sim::Model;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub mod config;

pub use crate::rundir::{checkpoint_path, default_run_dir, utc_stamp, CHECKPOINT};
pub use config::{read_config, Config, Schedule};

/// Episodes of the final evaluation (`eval.json`).
pub const FINAL_EPISODES: usize = 100;
/// Batch seed of the final evaluation: the same seeds as `shellflip eval --seed 0`,
/// which training never resets from (its seeds come from the run's RNG).
pub const FINAL_SEED: u64 = 0;

/// How a call to [`train`] ended.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // one per run
pub enum Outcome {
    /// All steps done; the final evaluation (also in `eval.json`).
    Finished(Table2),
    /// Stopped at an episode boundary and checkpointed; `--resume` continues.
    Interrupted { env_steps: u64 },
}

/// Knobs of a [`train`] call that do not change the result.
pub struct Options<'a> {
    /// Set (by Ctrl-C) to stop at the next episode boundary.
    pub stop: &'a AtomicBool,
    /// Stop at the first episode boundary at or after this many env steps (tests).
    pub stop_after_steps: Option<u64>,
    /// Draw the progress bar and print the summary.
    pub verbose: bool,
    /// Episodes of the final evaluation of a new run ([`FINAL_EPISODES`];
    /// fewer only to keep tests short). Recorded in config.json.
    pub final_episodes: usize,
    /// Stream train.mcap's channels on this server too (`--live`).
    pub live: Option<&'a Live>,
}

/// Where a run is: the training state is the [`Agent`]; this is the rest,
/// kept in the checkpoint's `extra`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Progress {
    /// Every finished training episode, re-logged on resume.
    history: Vec<Episode>,
    /// (success rate, −median adjustment time or −1e9, mean return) of the best validation so far.
    best: Option<(f64, f64, f64)>,
    /// Success rate of the latest validation.
    last_eval: Option<f64>,
    /// The configuration the checkpoint was made under (to notice an edited
    /// config.json on resume).
    #[serde(default, deserialize_with = "config::config_of_any_version")]
    config: Option<Config>,
    /// Validation rollouts in train.mcap at the checkpoint, and the log time
    /// (ns) where the next one goes: a resumed log copies those.
    #[serde(default)]
    log_rollouts: Option<(usize, u64)>,
    /// Every validation so far, also written to `validation.json`.
    #[serde(default)]
    validations: Vec<Validation>,
    /// Every restart so far, also written to `validation.json`.
    #[serde(default)]
    restarts: Vec<Restart>,
    /// Wall-clock seconds of training (episodes and validations) before this
    /// process took the run over (the sum over earlier processes of a resumed run).
    #[serde(default)]
    wall_s: f64,
}

/// One validation of a run: the current actor on the validation seeds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Validation {
    /// Env steps trained when it was made (all attempts together).
    pub env_steps: u64,
    /// Restarts made before it (0: the first attempt).
    pub attempt: u64,
    pub success_rate: f64,
    /// Median adjustment time of the recovered episodes (s), if any recovered.
    pub median_s: Option<f64>,
    /// Wall-clock seconds of training so far (not reproducible: a timing).
    pub wall_s: f64,
}

/// A restart of a run that had found no recovery (see [`Schedule::restart_after`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Restart {
    /// Env steps at which the new attempt began.
    pub env_steps: u64,
    /// Why the attempt was given up.
    pub why: String,
    /// Seed of the new attempt's agent (`ddpg::restart_seed`).
    pub seed: u64,
}

/// What `validation.json` holds: a run's learning curve on the validation
/// seeds, its restarts, and when it first validated at ≥ [`SOLVED`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ValidationFile {
    pub validations: Vec<Validation>,
    pub restarts: Vec<Restart>,
    /// Env steps of the first validation with success ≥ [`SOLVED`] (time to solve).
    pub solved_at_env_steps: Option<u64>,
    /// Wall-clock seconds of training at that validation.
    pub solved_at_wall_s: Option<f64>,
    /// Wall-clock seconds of the run so far, all processes of a resumed run
    /// together (at the end: training, validations and the final evaluation).
    pub wall_s: f64,
}

/// Validation success rate from which a run counts as solved (usable).
pub const SOLVED: f64 = 0.95;

impl Progress {
    /// The contents of `validation.json`.
    fn validation_file(&self) -> ValidationFile {
        let solved = self.validations.iter().find(|v| v.success_rate >= SOLVED);
        ValidationFile {
            validations: self.validations.clone(),
            restarts: self.restarts.clone(),
            solved_at_env_steps: solved.map(|v| v.env_steps),
            solved_at_wall_s: solved.map(|v| v.wall_s),
            wall_s: self.wall_s,
        }
    }

    /// Why the current attempt should be given up, if it should (see
    /// [`Schedule::restart_after`]). Checked when the episode that just ended (from
    /// `before` to `c.env_steps` env steps) crossed a multiple k of
    /// `h.restart_after` steps into the attempt, and only while another
    /// attempt would get past its warm-up. At k = 1: no
    /// validation of the attempt recovered anything and fewer than
    /// `h.restart_min_recovered` of its training episodes after its warm-up
    /// recovered (a noise-only warm-up episode from a reference start near
    /// upright can recover by luck). At k ≥ 2: no validation of the attempt
    /// reached `h.restart_min_success`.
    fn should_restart(
        &self,
        h: &Schedule,
        warmup_steps: u64,
        c: &Counters,
        before: u64,
    ) -> Option<String> {
        if h.restart_after == 0
            || c.restarts >= h.max_restarts
            || h.steps.saturating_sub(c.env_steps) <= warmup_steps
        {
            return None;
        }
        let k = (c.env_steps - c.attempt_start) / h.restart_after;
        if k == 0 || k == before.saturating_sub(c.attempt_start) / h.restart_after {
            return None;
        }
        let best = self
            .validations
            .iter()
            .filter(|v| v.attempt == c.restarts)
            .map(|v| v.success_rate)
            .fold(0.0, f64::max);
        if k >= 2 {
            return (h.restart_min_success > 0.0 && best < h.restart_min_success).then(|| {
                format!(
                    "its best validation recovered {:.0} % (< {:.0} %) in {} steps",
                    100.0 * best,
                    100.0 * h.restart_min_success,
                    c.env_steps - c.attempt_start
                )
            });
        }
        let recovered = self
            .history
            .iter()
            .filter(|e| e.env_steps > c.attempt_start + warmup_steps && e.recovered)
            .count();
        (best == 0.0 && recovered < h.restart_min_recovered).then(|| {
            format!(
                "{recovered} recovered training episodes after the warm-up and no successful validation in {} steps",
                c.env_steps - c.attempt_start
            )
        })
    }
}

/// A [`TrainEpisode`] as JSON can hold it: losses are `None` before learning starts.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Episode {
    episode: usize,
    env_steps: u64,
    ret: f64,
    length: usize,
    recovered: bool,
    critic_loss: Option<f64>,
    actor_loss: Option<f64>,
    steps_per_s: f64,
}

impl Episode {
    fn of(e: &TrainEpisode) -> Episode {
        let finite = |x: f64| x.is_finite().then_some(x);
        Episode {
            episode: e.episode,
            env_steps: e.env_steps,
            ret: e.ret,
            length: e.length,
            recovered: e.recovered,
            critic_loss: finite(e.critic_loss),
            actor_loss: finite(e.actor_loss),
            steps_per_s: e.steps_per_s,
        }
    }

    fn record(&self) -> TrainEpisode {
        TrainEpisode {
            episode: self.episode,
            env_steps: self.env_steps,
            ret: self.ret,
            length: self.length,
            recovered: self.recovered,
            critic_loss: self.critic_loss.unwrap_or(f64::NAN),
            actor_loss: self.actor_loss.unwrap_or(f64::NAN),
            steps_per_s: self.steps_per_s,
        }
    }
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
    hyper.validate()?;
    schedule.validate(&hyper)?;
    check_threads(threads, "--threads")?;
    if opts.final_episodes == 0 || opts.final_episodes > MAX_EPISODES {
        return Err(Error::new(format!(
            "the final evaluation needs 1 to {MAX_EPISODES} episodes"
        )));
    }
    let model = Model::from_xml_file(mjcf)?;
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
    let run = RunDir::create(dir)?;
    write_config(&run, &config)?;
    tch::set_num_threads(threads as i32);
    let agent = Agent::new(hyper, seed)?;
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
    let model = Model::from_xml_file(mjcf)?;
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
    config
        .validate(model.timestep())
        .map_err(|e| e.context(shown.display()))?;
    tch::set_num_threads(config.threads as i32);
    let (agent, progress, old_log) = match state {
        State::Configured => (
            Agent::new(config.hyper.clone(), config.seed)?,
            Progress::default(),
            None,
        ),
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
                return Err(Error::new(format!(
                    "the run in {} is finished ({} env steps, {} written): give --steps above {} to train on",
                    dir.display(),
                    agent.counters.env_steps,
                    crate::rundir::EVAL,
                    config.schedule.steps
                )));
            }
            (agent, progress, richest_log(&run)?)
        }
    };
    if extended {
        write_config(&run, &config)?;
        // The final evaluation of the shorter run no longer describes this one.
        if run.eval().exists() {
            std::fs::remove_file(run.eval())
                .context(format!("removing {}", run.eval().display()))?;
        }
    }
    run_loop(
        &model, &robot, &text, &run, &config, agent, progress, old_log, opts,
    )
}

/// The bytes of the run's earlier training log that hold the most messages:
/// `train.mcap`, or the `.partial` a killed process left (which may be newer).
fn richest_log(run: &RunDir) -> Result<Option<Vec<u8>>> {
    let done = run.train_log();
    let partial = crate::log::writer::partial_path(&done);
    let mut best: Option<(usize, Vec<u8>)> = None;
    for path in [done, partial] {
        if !path.exists() {
            continue;
        }
        let bytes = crate::log::reader::read_log_bytes(&path)?;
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

/// Trains until `config.schedule.steps`, validating and checkpointing on the way,
/// then evaluates the run's policy on the final seeds.
#[allow(clippy::too_many_arguments)]
fn run_loop(
    model: &Model,
    robot: &Robot,
    mjcf_text: &str,
    run: &RunDir,
    config: &Config,
    mut agent: Agent,
    mut progress: Progress,
    old_log: Option<Vec<u8>>,
    opts: &Options<'_>,
) -> Result<Outcome> {
    let dir = run.path();
    progress.config = Some(config.clone());
    let h = config.schedule.clone();
    let mut env = Env::new(model, robot, config.env)?;
    let mut env_wide = Env::new(model, robot, config.env_wide)?;
    let eval_threads = crate::eval::default_threads();
    let batch = Batch {
        model,
        robot,
        cfg: config.env,
        threads: eval_threads,
        record_poses: false,
    };
    let validation_seed = crate::rng::Rng::derive(config.seed, 3).next_u64();
    let references = if h.reference_start_fraction > 0.0 {
        let seed = crate::rng::Rng::derive(config.seed, 4).next_u64();
        reference_states(&mut env, seed, h.reference_episodes)?
    } else {
        Vec::new()
    };
    let mut log = open_log(
        run,
        opts.live,
        model,
        mjcf_text,
        config,
        &progress,
        old_log.as_deref(),
    )?;

    let bar = if opts.verbose {
        indicatif::ProgressBar::new(h.steps)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:28}] {human_pos}/{human_len} env steps, {per_sec}, ETA {eta} | {msg}",
        )
        .map_err(|e| Error::new(e.to_string()))?
        .progress_chars("=> "),
    );
    bar.set_position(agent.counters.env_steps);
    bar.reset_eta();
    let started = Instant::now();
    let steps_at_start = agent.counters.env_steps;

    while agent.counters.env_steps < h.steps {
        let stop_now = opts.stop.load(Ordering::SeqCst)
            || opts
                .stop_after_steps
                .is_some_and(|n| agent.counters.env_steps >= n);
        if stop_now {
            progress.log_rollouts = Some((log.rollouts(), log.next_slot_ns()));
            save(run, &agent, &progress, started)?;
            log.finish()?;
            bar.abandon();
            return Ok(Outcome::Interrupted {
                env_steps: agent.counters.env_steps,
            });
        }
        let seed = agent.rng().next_u64();
        let u = agent.rng().uniform();
        let before = agent.counters.env_steps;
        let t0 = Instant::now();
        let stats = if u < h.wide_start_fraction {
            agent.episode(&mut env_wide, |e| Ok(e.reset(seed)?))?
        } else if u < h.wide_start_fraction + h.reference_start_fraction {
            let snap = &references[(seed % references.len() as u64) as usize];
            agent.episode(&mut env, |e| Ok(e.reset_to_snapshot_seeded(snap, seed)?))?
        } else {
            agent.episode(&mut env, |e| Ok(e.reset(seed)?))?
        };
        let record = TrainEpisode {
            episode: agent.counters.episodes as usize - 1,
            env_steps: agent.counters.env_steps,
            ret: stats.ret,
            length: stats.length,
            recovered: stats.recovered,
            critic_loss: stats.critic_loss,
            actor_loss: stats.actor_loss,
            steps_per_s: stats.length as f64 / t0.elapsed().as_secs_f64().max(1e-9),
        };
        log.episode(&record)?;
        progress.history.push(Episode::of(&record));

        if before / h.eval_every != agent.counters.env_steps / h.eval_every {
            let policy = agent.policy().clone();
            let factory = move || Ok(Box::new(Ddpg::new(policy.clone())) as Box<dyn Controller>);
            let validation = Batch {
                record_poses: true,
                ..batch
            };
            let mut traces = validation.run(&factory, validation_seed, h.eval_episodes, 0)?;
            let row = crate::metrics::table2("ddpg", &traces, None);
            // Success, then speed, then (while nothing recovers yet) return.
            let mean_return = traces
                .iter()
                .map(|t| t.samples.iter().map(|s| s.reward).sum::<f64>())
                .sum::<f64>()
                / traces.len().max(1) as f64;
            let score = (
                row.success_rate,
                -row.adjustment_time_s.map_or(1e9, |s| s.median),
                mean_return,
            );
            if progress.best.is_none_or(|b| score > b) {
                progress.best = Some(score);
                agent.keep_as_best();
            }
            progress.last_eval = Some(row.success_rate);
            progress.validations.push(Validation {
                env_steps: agent.counters.env_steps,
                attempt: agent.counters.restarts,
                success_rate: row.success_rate,
                median_s: row.adjustment_time_s.map(|s| s.median),
                wall_s: progress.wall_s + started.elapsed().as_secs_f64(),
            });
            if opts.verbose {
                let median = row
                    .adjustment_time_s
                    .map_or("-".into(), |s| format!("{:.2} s", s.median));
                bar.suspend(|| {
                    use std::io::Write;
                    // A closed stderr must not stop training.
                    let _ = writeln!(
                        std::io::stderr(),
                        "validation at {} env steps: recovered {:.0} %, median adjustment {median}",
                        agent.counters.env_steps,
                        100.0 * row.success_rate
                    );
                });
            }
            // The 3D topics draw the first rollout of each validation (all of
            // them would make train.mcap tens of MB larger; docs/foxglove.md).
            for t in traces.iter_mut().skip(1) {
                t.poses = Vec::new();
            }
            for t in &traces {
                log.rollout(t)?;
            }
            progress.log_rollouts = Some((log.rollouts(), log.next_slot_ns()));
            save(run, &agent, &progress, started)?;
        }
        if let Some(why) =
            progress.should_restart(&h, config.hyper.warmup_steps, &agent.counters, before)
        {
            agent.restart(config.seed)?;
            progress.last_eval = None;
            progress.restarts.push(Restart {
                env_steps: agent.counters.env_steps,
                why: why.clone(),
                seed: crate::ddpg::restart_seed(config.seed, agent.counters.restarts),
            });
            if opts.verbose {
                bar.suspend(|| {
                    use std::io::Write;
                    let _ = writeln!(
                        std::io::stderr(),
                        "restart {} at {} env steps: {why}; new weights, replay and warm-up",
                        agent.counters.restarts,
                        agent.counters.env_steps
                    );
                });
            }
            save(run, &agent, &progress, started)?;
        }
        bar.set_position(agent.counters.env_steps);
        bar.set_message(status(&progress, agent.counters.episodes));
    }
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();

    let policy = agent.best_policy()?;
    let (row, _) = final_eval(&batch, &policy, config.final_episodes)?;
    run.write(
        crate::rundir::EVAL,
        serde_json::to_string_pretty(&row)?.as_bytes(),
    )?;
    progress.log_rollouts = Some((log.rollouts(), log.next_slot_ns()));
    save(run, &agent, &progress, started)?;
    log.finish()?;
    if opts.verbose {
        let done = agent.counters.env_steps - steps_at_start;
        crate::outln!(
            "trained {} episodes, {} env steps ({} updates) in {:.0} s: {:.0} env steps/s with learning; run in {}",
            agent.counters.episodes,
            agent.counters.env_steps,
            agent.counters.updates,
            wall,
            done as f64 / wall.max(1e-9),
            dir.display()
        )?;
        crate::outln!(
            "final evaluation, {} held-out seeds (eval --seed {FINAL_SEED}):",
            config.final_episodes
        )?;
        crate::eval::print_row(&row)?;
    }
    Ok(Outcome::Finished(row))
}

/// Writes the checkpoint and `validation.json` of the run in `run`; this
/// process has trained since `started`.
fn save(run: &RunDir, agent: &Agent, progress: &Progress, started: Instant) -> Result<()> {
    let mut p = progress.clone();
    p.wall_s += started.elapsed().as_secs_f64();
    agent.save(&run.checkpoint(), &serde_json::to_value(&p)?)?;
    run.write(
        crate::rundir::VALIDATION,
        serde_json::to_string_pretty(&p.validation_file())?.as_bytes(),
    )
}

/// Start states for reference state initialization (Peng et al. 2018): every
/// control step of `episodes` recoveries by the scripted swing, from the task's
/// own resets (seeds drawn from `seed`), up to the start of the recovered hold.
/// Only the states are used; the learner never sees the swing's actions.
pub fn reference_states(env: &mut Env<'_>, seed: u64, episodes: usize) -> Result<Vec<Snapshot>> {
    use crate::control::swing::{Swing, SwingGains};
    let mut swing = Swing::new(SwingGains::default());
    let mut states = Vec::new();
    for i in 0..episodes {
        swing.reset();
        let mut obs = env.reset(crate::eval::episode_seed(seed, i))?;
        let mut episode = Vec::new();
        loop {
            episode.push(env.snapshot());
            let step = env.step(swing.act(&obs, env.dt()))?;
            obs = step.obs;
            if step.terminated {
                let since = step.info.recovered_since.unwrap_or(step.info.t);
                episode.truncate((since / env.dt()).round() as usize);
                states.extend(episode);
                break;
            }
            if step.truncated {
                break;
            }
        }
    }
    if states.is_empty() {
        return Err(Error::new(
            "the scripted swing recovered in none of the reference episodes",
        ));
    }
    Ok(states)
}

/// The Table 2 row of `policy` on `episodes` final seeds, unpushed.
pub fn final_eval(
    batch: &Batch<'_>,
    policy: &Policy,
    episodes: usize,
) -> Result<(Table2, Vec<crate::rollout::Trace>)> {
    let p = policy.clone();
    let factory: Box<Factory<'_>> =
        Box::new(move || Ok(Box::new(Ddpg::new(p.clone())) as Box<dyn Controller>));
    let plan = EvalPlan {
        episodes,
        seed: FINAL_SEED,
        push: None,
        tolerance: false,
    };
    crate::eval::evaluate(batch, "ddpg", factory.as_ref(), &plan)
}

/// The progress bar's message: recent return, recent and validated success.
fn status(p: &Progress, episodes: u64) -> String {
    let recent = &p.history[p.history.len().saturating_sub(20)..];
    let n = recent.len().max(1) as f64;
    let ret = recent.iter().map(|e| e.ret).sum::<f64>() / n;
    let ok = recent.iter().filter(|e| e.recovered).count() as f64 / n;
    let val = p
        .last_eval
        .map_or("-".into(), |v| format!("{:.0} %", 100.0 * v));
    format!(
        "ep {episodes} | return {ret:.1} | recovered {:.0} % | validation {val}",
        100.0 * ok
    )
}

/// Opens `train.mcap` in the run directory: copies from `old` (the earlier
/// log of a resumed run) the training episodes and validation rollouts the
/// checkpoint has seen, and logs any trained episode the old log lacked (it
/// may have been cut short by a kill) from the checkpoint's history.
fn open_log(
    run: &RunDir,
    live: Option<&Live>,
    model: &Model,
    mjcf_text: &str,
    config: &Config,
    progress: &Progress,
    old: Option<&[u8]>,
) -> Result<TrainLog> {
    let info = RunInfo {
        controller: "ddpg".into(),
        seed: config.seed,
        mjcf_text: mjcf_text.to_string(),
        parameters: serde_json::to_value(config)?,
    };
    let history = &progress.history;
    let (mut log, copied) = TrainLog::resume(
        &run.train_log(),
        live,
        &info,
        model,
        old,
        history.len(),
        progress.log_rollouts,
    )?;
    for e in &history[copied.min(history.len())..] {
        log.episode(&e.record())?;
    }
    Ok(log)
}
