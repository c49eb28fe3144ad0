//! `shellflip train`: the flags of a DDPG run and what the command does
//! with them — a new run or `--resume`, Ctrl-C, the closing message. The
//! run itself is [`crate::train`].

use crate::ddpg::Hyper;
use crate::error::{Error, ErrorKind, Result};
use crate::log::Live;
use crate::train::{Config, Options, Outcome, Schedule, FINAL_EPISODES};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments of `shellflip train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: PathBuf,
    /// Run directory to create (default: `runs/<UTC time>`); it must not hold a run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seed of everything random in the run (weights, noise, minibatches, starts).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue the run in DIR from its checkpoint (from step 0 if it has
    /// none yet); seed, threads and hyperparameters come from DIR/config.json:
    /// a flag that contradicts it is an error, except a larger --steps, which
    /// extends the run.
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
    /// Episodes of the final evaluation (eval.json), on the seeds of `eval --seed 0`.
    #[arg(long, default_value_t = FINAL_EPISODES)]
    pub final_episodes: usize,
    #[command(flatten)]
    pub hyper: HyperArgs,
    #[command(flatten)]
    pub schedule: ScheduleArgs,
    /// The flags given on the command line (clap's ids) with their values,
    /// filled by [`given_flags`]: checked against config.json on resume.
    #[arg(skip)]
    pub given: Vec<(String, serde_json::Value)>,
}

/// The learner's flags: one per [`Hyper`] field, with its defaults.
#[derive(clap::Args, Debug, Clone)]
#[command(next_help_heading = "Learner (DDPG hyperparameters)")]
pub struct HyperArgs {
    /// Hidden layer widths of the actor (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "64,64")]
    pub actor_hidden: Vec<usize>,
    /// Hidden layer widths of the critic (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "128,128")]
    pub critic_hidden: Vec<usize>,
    /// Adam learning rate of the actor.
    #[arg(long, default_value_t = Hyper::default().actor_lr)]
    pub actor_lr: f64,
    /// Adam learning rate of the critic.
    #[arg(long, default_value_t = Hyper::default().critic_lr)]
    pub critic_lr: f64,
    /// Discount factor per control step (0.995 at 50 Hz: a 4 s horizon).
    #[arg(long, default_value_t = Hyper::default().gamma)]
    pub gamma: f64,
    /// Soft target update rate τ: target ← τ·online + (1 − τ)·target after every update.
    #[arg(long, default_value_t = Hyper::default().tau)]
    pub tau: f64,
    /// Transitions per minibatch.
    #[arg(long, default_value_t = Hyper::default().batch_size)]
    pub batch_size: usize,
    /// Replay buffer capacity (transitions); the oldest are overwritten.
    #[arg(long, default_value_t = Hyper::default().buffer_size)]
    pub buffer_size: usize,
    /// Environment steps of random (noise-only) actions before learning starts.
    #[arg(long, default_value_t = Hyper::default().warmup_steps)]
    pub warmup_steps: u64,
    /// Environment steps between two updates.
    #[arg(long, default_value_t = Hyper::default().update_every)]
    pub update_every: u64,
    /// Stationary standard deviation of the Ornstein–Uhlenbeck exploration noise (action units).
    #[arg(long, default_value_t = Hyper::default().noise_std)]
    pub noise_std: f64,
    /// Correlation time of the exploration noise (s).
    #[arg(long, default_value_t = Hyper::default().noise_tau_s)]
    pub noise_tau_s: f64,
    /// Stationary standard deviation of the noise during warm-up (the action is noise only).
    #[arg(long, default_value_t = Hyper::default().warmup_noise_std)]
    pub warmup_noise_std: f64,
    /// Roll |φ| (rad) from which the exploration noise fades out as the body nears upright.
    #[arg(long, default_value_t = Hyper::default().noise_fade_from)]
    pub noise_fade_from: f64,
    /// Roll |φ| (rad) past which only `noise_upright_std` is left: noisy legs cannot
    /// stand still for the recovered hold, so full noise there would hide the goal.
    #[arg(long, default_value_t = Hyper::default().noise_fade_to)]
    pub noise_fade_to: f64,
    /// Standard deviation of the noise once faded (near upright).
    #[arg(long, default_value_t = Hyper::default().noise_upright_std)]
    pub noise_upright_std: f64,
    /// Weight of the penalty on the actor's pre-tanh output (mean square) in
    /// its loss: keeps the actor out of tanh's flat tails and, where the
    /// critic has no opinion yet, at a ≈ 0 (straight legs).
    #[arg(long, default_value_t = Hyper::default().pre_tanh_penalty)]
    pub pre_tanh_penalty: f64,
    /// Momentum of the batch-norm running statistics.
    #[arg(long, default_value_t = Hyper::default().bn_momentum)]
    pub bn_momentum: f64,
    /// ε of batch normalization.
    #[arg(long, default_value_t = Hyper::default().bn_eps)]
    pub bn_eps: f64,
    /// N of the n-step return the critic regresses on:
    /// Σ_{k<m} γᵏ·r_{t+k} + γᵐ·(1 − done)·Q′(s_{t+m}, μ′(s_{t+m})), with
    /// m = min(N, steps to the episode's end). A reward reaches the value of
    /// the state N steps before it in one update instead of N; 1 is DDPG's
    /// one-step target (the default, 3, made every seed of the sweep learn:
    /// `docs/ddpg.md`).
    #[arg(long, default_value_t = Hyper::default().n_step)]
    pub n_step: u64,
    /// A second critic (TD3's clipped double-Q, Fujimoto et al. 2018): both
    /// critics regress on one target built from the smaller of their two
    /// target networks' values, against the overestimation the actor exploits.
    /// The actor ascends the first critic.
    #[arg(long, default_value_t = Hyper::default().twin_critics, num_args = 0..=1, default_missing_value = "true", action = clap::ArgAction::Set)]
    pub twin_critics: bool,
    /// Standard deviation of the Gaussian noise added to the target actor's
    /// action in the target (TD3's target policy smoothing; 0: off), so the
    /// critic cannot be exploited at a sharp peak of Q.
    #[arg(long, default_value_t = Hyper::default().target_noise)]
    pub target_noise: f64,
    /// Bound on the magnitude of that noise.
    #[arg(long, default_value_t = Hyper::default().target_noise_clip)]
    pub target_noise_clip: f64,
    /// Critic updates per actor update; the target networks are updated
    /// with the actor (TD3's delayed policy updates; 1: every update).
    #[arg(long, default_value_t = Hyper::default().policy_delay)]
    pub policy_delay: u64,
}

impl HyperArgs {
    /// The hyperparameters these flags give.
    pub fn hyper(&self) -> Hyper {
        Hyper {
            actor_hidden: self.actor_hidden.clone(),
            critic_hidden: self.critic_hidden.clone(),
            actor_lr: self.actor_lr,
            critic_lr: self.critic_lr,
            gamma: self.gamma,
            tau: self.tau,
            batch_size: self.batch_size,
            buffer_size: self.buffer_size,
            warmup_steps: self.warmup_steps,
            update_every: self.update_every,
            noise_std: self.noise_std,
            noise_tau_s: self.noise_tau_s,
            warmup_noise_std: self.warmup_noise_std,
            noise_fade_from: self.noise_fade_from,
            noise_fade_to: self.noise_fade_to,
            noise_upright_std: self.noise_upright_std,
            pre_tanh_penalty: self.pre_tanh_penalty,
            bn_momentum: self.bn_momentum,
            bn_eps: self.bn_eps,
            n_step: self.n_step,
            twin_critics: self.twin_critics,
            target_noise: self.target_noise,
            target_noise_clip: self.target_noise_clip,
            policy_delay: self.policy_delay,
        }
    }
}

/// The schedule's flags: one per [`Schedule`] field, with its defaults.
#[derive(clap::Args, Debug, Clone)]
#[command(next_help_heading = "Schedule (length, validation, start states, restarts)")]
pub struct ScheduleArgs {
    /// Environment steps to train for (the run ends at the first episode end past it).
    #[arg(long, default_value_t = Schedule::default().steps)]
    pub steps: u64,
    /// Fraction of training episodes that start from a wide random roll (exploring starts).
    #[arg(long, default_value_t = Schedule::default().wide_start_fraction)]
    pub wide_start_fraction: f64,
    /// Half-width of the roll angle of a wide start (rad).
    #[arg(long, default_value_t = Schedule::default().wide_roll)]
    pub wide_roll: f64,
    /// Half-width of the roll rate of a wide start (rad/s).
    #[arg(long, default_value_t = Schedule::default().wide_roll_rate)]
    pub wide_roll_rate: f64,
    /// Half-width of the hip angles of a wide start (rad).
    #[arg(long, default_value_t = Schedule::default().wide_leg)]
    pub wide_leg: f64,
    /// Fraction of training episodes that start from a state on a scripted
    /// recovery (reference state initialization; the scripted swing only
    /// supplies start states, never actions).
    #[arg(long, default_value_t = Schedule::default().reference_start_fraction)]
    pub reference_start_fraction: f64,
    /// Scripted recoveries whose states serve as reference starts.
    #[arg(long, default_value_t = Schedule::default().reference_episodes)]
    pub reference_episodes: usize,
    /// Environment steps between two evaluations on the validation seeds; the
    /// best evaluated actor is the run's policy.
    #[arg(long, default_value_t = Schedule::default().eval_every)]
    pub eval_every: u64,
    /// Episodes per validation evaluation (seeds disjoint from training and from eval.json's).
    #[arg(long, default_value_t = Schedule::default().eval_episodes)]
    pub eval_episodes: usize,
    /// Environment steps into an attempt after which a run that has found no
    /// recovery (no validation succeeded and fewer than `restart_min_recovered`
    /// training episodes after the warm-up recovered) starts afresh: new
    /// weights, empty replay, a new warm-up, all from a seed derived from the
    /// run's seed and the restart's number; at every further multiple of it,
    /// an attempt none of whose validations reached `restart_min_success`
    /// (if above 0) starts afresh too. The step budget (`steps`) is shared by all attempts,
    /// and the run's policy is the best validated actor of any attempt.
    /// 0: never restart.
    #[arg(long, default_value_t = Schedule::default().restart_after)]
    pub restart_after: u64,
    /// Recovered training episodes (after the warm-up) an attempt needs by
    /// `restart_after` steps, unless a validation succeeded, to be kept.
    #[arg(long, default_value_t = Schedule::default().restart_min_recovered)]
    pub restart_min_recovered: usize,
    /// Validation success an attempt must have reached by each further
    /// multiple of `restart_after` steps to be kept (0: no further checks).
    #[arg(long, default_value_t = Schedule::default().restart_min_success)]
    pub restart_min_success: f64,
    /// Most restarts a run makes.
    #[arg(long, default_value_t = Schedule::default().max_restarts)]
    pub max_restarts: u64,
    /// The task to train and validate on: `nominal` or `randomized` (`docs/task.md`).
    #[arg(long, value_parser = super::task_parser(), default_value_t = Schedule::default().task)]
    pub task: crate::env::Task,
    /// Weight of the reward's action-rate penalty per unit of |a_k − a_(k−1)| (0: none).
    #[arg(long, default_value_t = Schedule::default().action_rate_penalty)]
    pub action_rate_penalty: f64,
}

impl ScheduleArgs {
    /// The schedule these flags give.
    pub fn schedule(&self) -> Schedule {
        Schedule {
            steps: self.steps,
            wide_start_fraction: self.wide_start_fraction,
            wide_roll: self.wide_roll,
            wide_roll_rate: self.wide_roll_rate,
            wide_leg: self.wide_leg,
            reference_start_fraction: self.reference_start_fraction,
            reference_episodes: self.reference_episodes,
            eval_every: self.eval_every,
            eval_episodes: self.eval_episodes,
            restart_after: self.restart_after,
            restart_min_recovered: self.restart_min_recovered,
            restart_min_success: self.restart_min_success,
            max_restarts: self.max_restarts,
            task: self.task,
            action_rate_penalty: self.action_rate_penalty,
        }
    }
}

/// The flags given on the command line, as (clap's id, value as JSON in the
/// shape config.json holds it): what `--resume` checks against the run.
pub fn given_flags(m: &clap::ArgMatches, a: &Args) -> Vec<(String, serde_json::Value)> {
    let hyper = serde_json::to_value(a.hyper.hyper()).unwrap_or_default();
    let schedule = serde_json::to_value(a.schedule.schedule()).unwrap_or_default();
    m.ids()
        .filter_map(|id| {
            let id = id.as_str();
            let value = match id {
                "seed" => serde_json::json!(a.seed),
                "threads" => serde_json::json!(a.threads),
                "final_episodes" => serde_json::json!(a.final_episodes),
                other => hyper.get(other).or_else(|| schedule.get(other))?.clone(),
            };
            let typed = m.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
            typed.then(|| (id.to_string(), value))
        })
        .collect()
}

/// Applies the flags given with `--resume` (`given`: each flag's id, as
/// clap names it, and its value as JSON) to the run's `config`: a flag equal
/// to the config is fine, a larger `--steps` extends the run, anything else
/// that differs is an error.
pub fn apply_resume_flags(
    config: &mut Config,
    given: &[(String, serde_json::Value)],
) -> Result<()> {
    let hyper = serde_json::to_value(&config.hyper)?;
    let schedule = serde_json::to_value(&config.schedule)?;
    for (id, value) in given {
        let flag = format!("--{}", id.replace('_', "-"));
        let current = match id.as_str() {
            "seed" => serde_json::json!(config.seed),
            "threads" => serde_json::json!(config.threads),
            "final_episodes" => serde_json::json!(config.final_episodes),
            "steps" => {
                let want = value.as_u64().unwrap_or(0);
                let steps = &mut config.schedule.steps;
                if want < *steps {
                    return Err(Error::new(format!(
                        "{flag} {want} is below the run's {steps} (config.json): a run can be extended, not shortened"
                    )));
                }
                *steps = want;
                continue;
            }
            other => match hyper.get(other).or_else(|| schedule.get(other)) {
                Some(v) => v.clone(),
                None => {
                    return Err(Error::new(format!(
                        "{flag} cannot be given with --resume: the run's settings come from its config.json"
                    )))
                }
            },
        };
        if *value != current {
            return Err(Error::new(format!(
                "{flag} {} contradicts the run's config.json ({current}): a resumed run keeps its settings; only a larger --steps extends it",
                show(value)
            )));
        }
    }
    Ok(())
}

/// A flag's value as typed (lists comma-separated).
fn show(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Array(a) => a.iter().map(show).collect::<Vec<_>>().join(","),
        other => other.to_string(),
    }
}

/// A run directory's refusal (`crate::rundir`) with the flags that get past
/// it; other errors unchanged.
fn with_hint(e: Error, dir: &Path) -> Error {
    let d = dir.display();
    let hint = match e.kind() {
        ErrorKind::RunExists => format!("continue it with --resume {d} or choose another --out"),
        ErrorKind::NotEmpty => "choose a new or empty --out".to_string(),
        ErrorKind::NoRun => format!("start one with --out {d}"),
        _ => return e,
    };
    Error::of_kind(e.kind(), format!("{e}; {hint}"))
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
        final_episodes: args.final_episodes,
        live: live.as_ref(),
    };
    let (dir, outcome) = match &args.resume {
        Some(dir) => {
            let amend = |c: &mut Config| apply_resume_flags(c, &args.given);
            (
                dir.clone(),
                crate::train::resume_with(&args.mjcf, dir, amend, &opts)
                    .map_err(|e| with_hint(e, dir))?,
            )
        }
        None => {
            let dir = args
                .out
                .clone()
                .unwrap_or_else(crate::rundir::default_run_dir);
            let threads = args.threads.unwrap_or(1);
            let (hyper, schedule) = (args.hyper.hyper(), args.schedule.schedule());
            (
                dir.clone(),
                crate::train::start(&args.mjcf, &dir, args.seed, threads, hyper, schedule, &opts)
                    .map_err(|e| with_hint(e, &dir))?,
            )
        }
    };
    if let Outcome::Interrupted { env_steps } = outcome {
        crate::outln!(
            "interrupted after {env_steps} env steps; checkpoint saved. Continue with: shellflip train {} --resume {}",
            args.mjcf.display(),
            dir.display()
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// `shellflip train MJCF` alone.
    #[derive(Parser)]
    struct Bare {
        #[command(flatten)]
        args: Args,
    }

    #[test]
    fn the_flags_defaults_are_the_librarys() {
        let bare = Bare::parse_from(["train", "robot.xml"]).args;
        assert_eq!(bare.hyper.hyper(), Hyper::default());
        assert_eq!(bare.schedule.schedule(), Schedule::default());
        let set = Bare::parse_from(["train", "robot.xml", "--gamma", "0.9", "--eval-every", "7"]);
        assert_eq!(set.args.hyper.hyper().gamma, 0.9);
        assert_eq!(set.args.schedule.schedule().eval_every, 7);
    }

    #[test]
    fn resume_flags_keep_the_run_or_extend_it() {
        let mut config = Config::new(
            std::path::Path::new("robot.xml"),
            "<mujoco/>",
            3,
            1,
            Hyper::default(),
            Schedule::default(),
            FINAL_EPISODES,
            0,
        );
        let given = |id: &str, v: serde_json::Value| vec![(id.to_string(), v)];
        let same = given("gamma", serde_json::json!(Hyper::default().gamma));
        apply_resume_flags(&mut config, &same).unwrap();
        let err = apply_resume_flags(&mut config, &given("eval_every", serde_json::json!(5)));
        assert!(err
            .unwrap_err()
            .to_string()
            .contains("--eval-every 5 contradicts"));
        let err = apply_resume_flags(&mut config, &given("steps", serde_json::json!(10)));
        assert!(err.unwrap_err().to_string().contains("not shortened"));
        apply_resume_flags(&mut config, &given("steps", serde_json::json!(300_000))).unwrap();
        assert_eq!(config.schedule.steps, 300_000);
    }

    #[test]
    fn every_field_a_refusal_can_name_is_a_flag() {
        use clap::CommandFactory;
        let cmd = Bare::command();
        let longs: Vec<String> = cmd
            .get_arguments()
            .filter_map(|a| a.get_long())
            .map(|l| format!("--{l}"))
            .collect();
        let hyper = serde_json::to_value(Hyper::default()).unwrap();
        let schedule = serde_json::to_value(Schedule::default()).unwrap();
        let fields = hyper
            .as_object()
            .unwrap()
            .keys()
            .chain(schedule.as_object().unwrap().keys());
        for field in fields
            .map(String::as_str)
            .chain(["threads", "final_episodes"])
        {
            let flag = crate::cli::flag(field);
            assert!(longs.contains(&flag), "{field}: no {flag} in {longs:?}");
        }
        // A refusal comes out naming the flags.
        let bad = Hyper {
            buffer_size: 10,
            ..Hyper::default()
        };
        let err = crate::cli::in_flags(bad.validate().unwrap_err()).to_string();
        assert!(
            err.contains("--buffer-size must be at least --batch-size"),
            "{err}"
        );
    }
}
