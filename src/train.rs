//! `shellflip train`: a DDPG run — run directory, progress bar, validation,
//! checkpoints, Ctrl-C and exact resume. The algorithm is in [`crate::control::ddpg`].
//!
//! A run directory holds `config.json` (seed, threads, every hyperparameter),
//! `checkpoint.bin` (the whole training state, written atomically),
//! `train.mcap` (the training curve and validation rollouts) and `eval.json`
//! (the final Table 2 row). A run stops only at episode boundaries, so a
//! checkpoint never holds half an episode and resuming replays nothing.

use crate::control::ddpg::{Agent, Ddpg, Hyper, Policy};
use crate::control::Controller;
use crate::env::{Env, EnvConfig, ResetNoise, Snapshot};
use crate::error::{Context, Error, Result};
use crate::eval::{Batch, EvalPlan, Factory};
use crate::log::{Live, RunInfo, TrainEpisode, TrainLog};
use crate::metrics::Table2;
use crate::robot::Robot;
use crate::sim::Model;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// File name of the checkpoint in a run directory.
pub const CHECKPOINT: &str = "checkpoint.bin";
/// Episodes of the final evaluation (`eval.json`).
pub const FINAL_EPISODES: usize = 100;
/// Batch seed of the final evaluation: the same seeds as `shellflip eval --seed 0`,
/// which training never resets from (its seeds come from the run's RNG).
pub const FINAL_SEED: u64 = 0;

/// The checkpoint of the run in `dir`.
pub fn checkpoint_path(dir: &Path) -> PathBuf {
    dir.join(CHECKPOINT)
}

/// Arguments of `shellflip train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: PathBuf,
    /// Run directory to create (default: runs/<UTC time>); it must not hold a run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seed of everything random in the run (weights, noise, minibatches, starts).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue the run in DIR from its checkpoint; seed, threads and
    /// hyperparameters then come from DIR/config.json.
    #[arg(long, conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Torch threads for the network updates (default 1: the networks are
    /// small and a second OpenMP thread only contends with the physics; see
    /// docs/ddpg.md). Same seed and thread count give the same run.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also stream train.mcap's channels to Foxglove over WebSocket on ADDR
    /// (default 127.0.0.1:8765) while training.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = crate::log::live::DEFAULT_ADDR,
          value_parser = crate::log::live::parse_addr)]
    pub live: Option<std::net::SocketAddr>,
    #[command(flatten)]
    pub hyper: Hyper,
}

/// What defines a run besides the model: written to `config.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// `shellflip` version that made the run.
    pub program: String,
    pub mjcf: PathBuf,
    pub mjcf_sha256: String,
    pub seed: u64,
    /// Torch intra-op threads of the updates.
    pub threads: usize,
    pub hyper: Hyper,
    /// Environment of the plain training episodes and of every evaluation.
    pub env: EnvConfig,
    /// Environment of the wide-start training episodes (only the reset noise differs).
    pub env_wide: EnvConfig,
    pub final_episodes: usize,
    pub final_seed: u64,
}

impl Config {
    /// The configuration of a new run.
    pub fn new(
        mjcf: &Path,
        mjcf_text: &str,
        seed: u64,
        threads: usize,
        hyper: Hyper,
        final_episodes: usize,
    ) -> Config {
        let env = EnvConfig::default();
        let env_wide = EnvConfig {
            reset_noise: ResetNoise {
                roll: hyper.wide_roll,
                roll_rate: hyper.wide_roll_rate,
                leg: hyper.wide_leg,
            },
            ..env
        };
        Config {
            program: format!("shellflip {}", env!("CARGO_PKG_VERSION")),
            mjcf: mjcf.to_path_buf(),
            mjcf_sha256: sha256_hex(mjcf_text.as_bytes()),
            seed,
            threads,
            hyper,
            env,
            env_wide,
            final_episodes,
            final_seed: FINAL_SEED,
        }
    }
}

/// How a call to [`train`] ended.
#[derive(Debug, Clone, PartialEq)]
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

/// Starts a new run in `dir` (created; it must not hold a run already).
pub fn start(
    mjcf: &Path,
    dir: &Path,
    seed: u64,
    threads: usize,
    hyper: Hyper,
    opts: &Options<'_>,
) -> Result<Outcome> {
    hyper.validate()?;
    if threads == 0 {
        return Err(Error::new("--threads must be at least 1"));
    }
    if dir.join("config.json").exists() || checkpoint_path(dir).exists() {
        return Err(Error::new(format!(
            "{} already holds a run: continue it with --resume {0} or choose another --out",
            dir.display()
        )));
    }
    let text = std::fs::read_to_string(mjcf).context(format!("reading {}", mjcf.display()))?;
    let model = Model::from_xml_file(mjcf)?;
    let robot = Robot::new(&model)?;
    std::fs::create_dir_all(dir).context(format!("creating run directory {}", dir.display()))?;
    if opts.final_episodes == 0 {
        return Err(Error::new(
            "the final evaluation needs at least one episode",
        ));
    }
    let config = Config::new(
        mjcf,
        &text,
        seed,
        threads,
        hyper.clone(),
        opts.final_episodes,
    );
    write_atomic(
        &dir.join("config.json"),
        serde_json::to_string_pretty(&config)?.as_bytes(),
    )?;
    tch::set_num_threads(threads as i32);
    let agent = Agent::new(hyper, seed)?;
    run_loop(
        &model,
        &robot,
        &text,
        dir,
        &config,
        agent,
        Progress::default(),
        opts,
    )
}

/// Continues the run in `dir` from its checkpoint.
pub fn resume(mjcf: &Path, dir: &Path, opts: &Options<'_>) -> Result<Outcome> {
    if !dir.is_dir() {
        return Err(Error::new(format!(
            "run directory {} does not exist",
            dir.display()
        )));
    }
    let cfg_path = dir.join("config.json");
    let cfg_text =
        std::fs::read_to_string(&cfg_path).context(format!("reading {}", cfg_path.display()))?;
    let config: Config =
        serde_json::from_str(&cfg_text).context(format!("parsing {}", cfg_path.display()))?;
    let text = std::fs::read_to_string(mjcf).context(format!("reading {}", mjcf.display()))?;
    if sha256_hex(text.as_bytes()) != config.mjcf_sha256 {
        return Err(Error::new(format!(
            "{} is not the model the run in {} was trained on (sha256 differs)",
            mjcf.display(),
            dir.display()
        )));
    }
    let model = Model::from_xml_file(mjcf)?;
    let robot = Robot::new(&model)?;
    tch::set_num_threads(config.threads as i32);
    let (agent, extra) = Agent::load(&checkpoint_path(dir), &config.hyper)?;
    let progress: Progress =
        serde_json::from_value(extra).context("reading the checkpoint's progress")?;
    run_loop(&model, &robot, &text, dir, &config, agent, progress, opts)
}

/// Trains until `config.hyper.steps`, validating and checkpointing on the way,
/// then evaluates the run's policy on the final seeds.
#[allow(clippy::too_many_arguments)]
fn run_loop(
    model: &Model,
    robot: &Robot,
    mjcf_text: &str,
    dir: &Path,
    config: &Config,
    mut agent: Agent,
    mut progress: Progress,
    opts: &Options<'_>,
) -> Result<Outcome> {
    let h = config.hyper.clone();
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
    let mut log = open_log(dir, opts.live, model, mjcf_text, config, &progress.history)?;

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
            agent.save(&checkpoint_path(dir), &serde_json::to_value(&progress)?)?;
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
            agent.episode(&mut env, |e| Ok(e.reset_to_snapshot(snap)?))?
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
            if opts.verbose {
                let median = row
                    .adjustment_time_s
                    .map_or("-".into(), |s| format!("{:.2} s", s.median));
                bar.suspend(|| {
                    eprintln!(
                        "validation at {} env steps: recovered {:.0} %, median adjustment {median}",
                        agent.counters.env_steps,
                        100.0 * row.success_rate
                    )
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
            agent.save(&checkpoint_path(dir), &serde_json::to_value(&progress)?)?;
        }
        bar.set_position(agent.counters.env_steps);
        bar.set_message(status(&progress, agent.counters.episodes));
    }
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();

    let policy = agent.best_policy()?;
    let (row, _) = final_eval(&batch, &policy, config.final_episodes)?;
    write_atomic(
        &dir.join("eval.json"),
        serde_json::to_string_pretty(&row)?.as_bytes(),
    )?;
    agent.save(&checkpoint_path(dir), &serde_json::to_value(&progress)?)?;
    log.finish()?;
    if opts.verbose {
        let done = agent.counters.env_steps - steps_at_start;
        println!(
            "trained {} episodes, {} env steps ({} updates) in {:.0} s: {:.0} env steps/s with learning; run in {}",
            agent.counters.episodes,
            agent.counters.env_steps,
            agent.counters.updates,
            wall,
            done as f64 / wall.max(1e-9),
            dir.display()
        );
        println!(
            "final evaluation, {} held-out seeds (eval --seed {FINAL_SEED}):",
            config.final_episodes
        );
        crate::eval::print_row(&row);
    }
    Ok(Outcome::Finished(row))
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

/// Opens `train.mcap` in `dir` and writes the episodes already trained
/// (all of them again on a resume, so the file is always complete).
fn open_log(
    dir: &Path,
    live: Option<&Live>,
    model: &Model,
    mjcf_text: &str,
    config: &Config,
    history: &[Episode],
) -> Result<TrainLog> {
    let info = RunInfo {
        controller: "ddpg".into(),
        seed: config.seed,
        mjcf_text: mjcf_text.to_string(),
        parameters: serde_json::to_value(config)?,
    };
    let mut log = TrainLog::create(&dir.join("train.mcap"), live, &info, model)?;
    for e in history {
        log.episode(&e.record())?;
    }
    Ok(log)
}

/// Writes `bytes` to `path` through a temporary file and a rename.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .context(format!("writing {}", path.display()))
}

/// Lower-case hex SHA-256.
fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `runs/<UTC time>` for the current time, e.g. `runs/20261214T055600Z`.
pub fn default_run_dir() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(utc_stamp(secs))
}

/// `YYYYMMDDTHHMMSSZ` for `secs` since the Unix epoch (proleptic Gregorian).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Set by the Ctrl-C handler.
static STOP: AtomicBool = AtomicBool::new(false);

/// Runs `shellflip train`.
pub fn run(args: Args) -> Result<()> {
    ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst))
        .map_err(|e| Error::new(format!("installing the Ctrl-C handler: {e}")))?;
    let live = args.live.map(Live::start).transpose()?;
    if let Some(l) = &live {
        eprintln!("live: Foxglove WebSocket on ws://{}", l.addr());
    }
    let opts = Options {
        stop: &STOP,
        stop_after_steps: None,
        verbose: true,
        final_episodes: FINAL_EPISODES,
        live: live.as_ref(),
    };
    let (dir, outcome) = match &args.resume {
        Some(dir) => (dir.clone(), resume(&args.mjcf, dir, &opts)?),
        None => {
            let dir = args.out.clone().unwrap_or_else(default_run_dir);
            let threads = args.threads.unwrap_or(1);
            (
                dir.clone(),
                start(&args.mjcf, &dir, args.seed, threads, args.hyper, &opts)?,
            )
        }
    };
    if let Outcome::Interrupted { env_steps } = outcome {
        println!(
            "interrupted after {env_steps} env steps; checkpoint saved. Continue with: shellflip train {} --resume {}",
            args.mjcf.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Training throughput on `model` with `threads` torch threads (set
/// globally, as `train` does): env steps/s of DDPG with the default
/// hyperparameters' updates and without any (acting through the actor with
/// noise and storing transitions only), each over `steps` env steps.
pub fn bench_training(
    model: &Model,
    robot: &Robot,
    steps: u64,
    threads: usize,
) -> Result<(f64, f64)> {
    if threads == 0 {
        return Err(Error::new("--threads must be at least 1"));
    }
    tch::set_num_threads(threads as i32);
    let measure = |update_every: u64| -> Result<f64> {
        let hyper = Hyper {
            warmup_steps: 0,
            update_every,
            ..Hyper::default()
        };
        let mut agent = Agent::new(hyper, 0)?;
        let mut env = Env::new(model, robot, EnvConfig::default())?;
        let mut seed = 0;
        let start = Instant::now();
        while agent.counters.env_steps < steps {
            seed += 1;
            agent.episode(&mut env, |e| Ok(e.reset(seed)?))?;
        }
        Ok(agent.counters.env_steps as f64 / start.elapsed().as_secs_f64().max(1e-9))
    };
    let with = measure(Hyper::default().update_every)?;
    let without = measure(u64::MAX)?;
    Ok((with, without))
}
