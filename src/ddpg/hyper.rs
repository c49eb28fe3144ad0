//! The hyperparameters of the learner, with the defaults `shellflip train --help` shows.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Every DDPG hyperparameter, with the defaults of `shellflip train` (see `docs/ddpg.md`).
#[derive(clap::Args, Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hyper {
    /// Environment steps to train for (the run ends at the first episode end past it).
    #[arg(long, default_value_t = 250_000)]
    pub steps: u64,
    /// Hidden layer widths of the actor (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "64,64")]
    pub actor_hidden: Vec<usize>,
    /// Hidden layer widths of the critic (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "128,128")]
    pub critic_hidden: Vec<usize>,
    /// Adam learning rate of the actor.
    #[arg(long, default_value_t = 3e-4)]
    pub actor_lr: f64,
    /// Adam learning rate of the critic.
    #[arg(long, default_value_t = 5e-4)]
    pub critic_lr: f64,
    /// Discount factor per control step (0.995 at 50 Hz: a 4 s horizon).
    #[arg(long, default_value_t = 0.995)]
    pub gamma: f64,
    /// Soft target update rate τ: target ← τ·online + (1 − τ)·target after every update.
    #[arg(long, default_value_t = 0.005)]
    pub tau: f64,
    /// Transitions per minibatch.
    #[arg(long, default_value_t = 256)]
    pub batch_size: usize,
    /// Replay buffer capacity (transitions); the oldest are overwritten.
    #[arg(long, default_value_t = 200_000)]
    pub buffer_size: usize,
    /// Environment steps of random (noise-only) actions before learning starts.
    #[arg(long, default_value_t = 5_000)]
    pub warmup_steps: u64,
    /// Environment steps between two updates.
    #[arg(long, default_value_t = 2)]
    pub update_every: u64,
    /// Stationary standard deviation of the Ornstein–Uhlenbeck exploration noise (action units).
    #[arg(long, default_value_t = 0.5)]
    pub noise_std: f64,
    /// Correlation time of the exploration noise (s).
    #[arg(long, default_value_t = 1.0)]
    pub noise_tau_s: f64,
    /// Stationary standard deviation of the noise during warm-up (the action is noise only).
    #[arg(long, default_value_t = 0.8)]
    pub warmup_noise_std: f64,
    /// Roll |φ| (rad) from which the exploration noise fades out as the body nears upright.
    #[arg(long, default_value_t = 1.6)]
    pub noise_fade_from: f64,
    /// Roll |φ| (rad) past which only `noise_upright_std` is left: noisy legs cannot
    /// stand still for the recovered hold, so full noise there would hide the goal.
    #[arg(long, default_value_t = 2.6)]
    pub noise_fade_to: f64,
    /// Standard deviation of the noise once faded (near upright).
    #[arg(long, default_value_t = 0.05)]
    pub noise_upright_std: f64,
    /// Weight of the penalty on the actor's pre-tanh output (mean square) in
    /// its loss: keeps the actor out of tanh's flat tails and, where the
    /// critic has no opinion yet, at a ≈ 0 (straight legs).
    #[arg(long, default_value_t = 0.0)]
    pub pre_tanh_penalty: f64,
    /// Momentum of the batch-norm running statistics.
    #[arg(long, default_value_t = 0.1)]
    pub bn_momentum: f64,
    /// ε of batch normalization.
    #[arg(long, default_value_t = 1e-5)]
    pub bn_eps: f64,
    /// Fraction of training episodes that start from a wide random roll (exploring starts).
    #[arg(long, default_value_t = 0.0)]
    pub wide_start_fraction: f64,
    /// Half-width of the roll angle of a wide start (rad).
    #[arg(long, default_value_t = 1.3)]
    pub wide_roll: f64,
    /// Half-width of the roll rate of a wide start (rad/s).
    #[arg(long, default_value_t = 3.0)]
    pub wide_roll_rate: f64,
    /// Half-width of the hip angles of a wide start (rad).
    #[arg(long, default_value_t = 0.5)]
    pub wide_leg: f64,
    /// Fraction of training episodes that start from a state on a scripted
    /// recovery (reference state initialization; the scripted swing only
    /// supplies start states, never actions).
    #[arg(long, default_value_t = 0.5)]
    pub reference_start_fraction: f64,
    /// Scripted recoveries whose states serve as reference starts.
    #[arg(long, default_value_t = 10)]
    pub reference_episodes: usize,
    /// Environment steps between two evaluations on the validation seeds; the
    /// best evaluated actor is the run's policy.
    #[arg(long, default_value_t = 10_000)]
    pub eval_every: u64,
    /// Episodes per validation evaluation (seeds disjoint from training and from eval.json's).
    #[arg(long, default_value_t = 20)]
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
    #[arg(long, default_value_t = 50_000)]
    pub restart_after: u64,
    /// Recovered training episodes (after the warm-up) an attempt needs by
    /// `restart_after` steps, unless a validation succeeded, to be kept.
    #[arg(long, default_value_t = 2)]
    pub restart_min_recovered: usize,
    /// Validation success an attempt must have reached by each further
    /// multiple of `restart_after` steps to be kept (0: no further checks).
    #[arg(long, default_value_t = 0.0)]
    pub restart_min_success: f64,
    /// Most restarts a run makes.
    #[arg(long, default_value_t = 3)]
    pub max_restarts: u64,
    /// N of the n-step return the critic regresses on:
    /// Σ_{k<m} γᵏ·r_{t+k} + γᵐ·(1 − done)·Q′(s_{t+m}, μ′(s_{t+m})), with
    /// m = min(N, steps to the episode's end). A reward reaches the value of
    /// the state N steps before it in one update instead of N; 1 is DDPG's
    /// one-step target (the default, 3, made every seed of the sweep learn:
    /// `docs/ddpg.md`).
    #[arg(long, default_value_t = 3)]
    #[serde(default = "one")]
    pub n_step: u64,
    /// A second critic (TD3's clipped double-Q, Fujimoto et al. 2018): both
    /// critics regress on one target built from the smaller of their two
    /// target networks' values, against the overestimation the actor exploits.
    /// The actor ascends the first critic.
    #[arg(long, default_value_t = false, num_args = 0..=1, default_missing_value = "true", action = clap::ArgAction::Set)]
    #[serde(default)]
    pub twin_critics: bool,
    /// Standard deviation of the Gaussian noise added to the target actor's
    /// action in the target (TD3's target policy smoothing; 0: off), so the
    /// critic cannot be exploited at a sharp peak of Q.
    #[arg(long, default_value_t = 0.0)]
    #[serde(default)]
    pub target_noise: f64,
    /// Bound on the magnitude of that noise.
    #[arg(long, default_value_t = 0.5)]
    #[serde(default = "half")]
    pub target_noise_clip: f64,
    /// Critic updates per actor update; the target networks are updated
    /// with the actor (TD3's delayed policy updates; 1: every update).
    #[arg(long, default_value_t = 1)]
    #[serde(default = "one")]
    pub policy_delay: u64,
}

/// [`Hyper::n_step`] and [`Hyper::policy_delay`] of files written before they
/// existed (one-step DDPG, every update).
pub(super) fn one() -> u64 {
    1
}

/// Default of [`Hyper::target_noise_clip`] in files written before it existed.
pub(super) fn half() -> f64 {
    0.5
}

impl Hyper {
    /// Whether `other` is these hyperparameters but for the training length,
    /// the one setting a resumed run may extend.
    pub fn same_but_steps(&self, other: &Hyper) -> bool {
        Hyper {
            steps: self.steps,
            ..other.clone()
        } == *self
    }

    /// A one-line error if the values cannot train.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str| Err(Error::new(format!("invalid hyperparameter: {what}")));
        // Sizes first: each bounds an allocation or a loop.
        let widths = self.actor_hidden.iter().chain(&self.critic_hidden);
        if self.actor_hidden.len() > 8
            || self.critic_hidden.len() > 8
            || widths.clone().any(|&w| w > 4096)
        {
            return bad("at most 8 hidden layers of at most 4096 units each");
        }
        if self.steps > 1_000_000_000 || self.warmup_steps > 1_000_000_000 {
            return bad("--steps and --warmup-steps must be at most 1000000000");
        }
        if self.batch_size > 65_536 || self.buffer_size > 10_000_000 {
            return bad("--batch-size must be at most 65536 and --buffer-size at most 10000000");
        }
        if self.reference_episodes > 1_000 {
            return bad("--reference-episodes must be at most 1000");
        }
        if self.actor_hidden.is_empty() || self.actor_hidden.contains(&0) {
            return bad("--actor-hidden needs at least one non-zero width");
        }
        if self.critic_hidden.is_empty() || self.critic_hidden.contains(&0) {
            return bad("--critic-hidden needs at least one non-zero width");
        }
        if self.batch_size < 2 {
            return bad("--batch-size must be at least 2 (batch normalization)");
        }
        if self.buffer_size < self.batch_size {
            return bad("--buffer-size must be at least --batch-size");
        }
        if self.eval_every == 0 || self.eval_episodes == 0 {
            return bad("--eval-every and --eval-episodes must be at least 1");
        }
        if self.update_every == 0 {
            return bad("--update-every must be at least 1");
        }
        if !(1..=1_000).contains(&self.n_step) || !(1..=1_000).contains(&self.policy_delay) {
            return bad("--n-step and --policy-delay must be in 1..=1000");
        }
        if !(0.0..1.0).contains(&self.gamma) || !(0.0..=1.0).contains(&self.tau) {
            return bad("--gamma must be in [0, 1) and --tau in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.wide_start_fraction)
            || !(0.0..=1.0).contains(&self.reference_start_fraction)
            || self.wide_start_fraction + self.reference_start_fraction > 1.0
        {
            return bad("--wide-start-fraction and --reference-start-fraction must be in [0, 1] and sum to at most 1");
        }
        if !(0.0..=1.0).contains(&self.restart_min_success) {
            return bad("--restart-min-success must be in [0, 1]");
        }
        if self.restart_after > 0 && self.restart_after <= self.warmup_steps {
            return bad("--restart-after must be 0 (never) or more than --warmup-steps");
        }
        if self.reference_start_fraction > 0.0 && self.reference_episodes == 0 {
            return bad("--reference-start-fraction needs --reference-episodes of at least 1");
        }
        if self.noise_fade_from.is_nan()
            || self.noise_fade_to.is_nan()
            || self.noise_fade_from >= self.noise_fade_to
        {
            return bad("--noise-fade-from must be below --noise-fade-to");
        }
        let positive = [self.actor_lr, self.critic_lr, self.noise_tau_s, self.bn_eps];
        let non_negative = [
            self.noise_std,
            self.warmup_noise_std,
            self.noise_upright_std,
            self.pre_tanh_penalty,
            self.target_noise,
            self.target_noise_clip,
            self.bn_momentum,
            self.wide_roll,
            self.wide_roll_rate,
            self.wide_leg,
        ];
        if positive.iter().any(|v| !(v.is_finite() && *v > 0.0))
            || non_negative.iter().any(|v| !(v.is_finite() && *v >= 0.0))
        {
            return bad(
                "learning rates, noise time and ε must be positive; noises, their clip and start widths non-negative",
            );
        }
        Ok(())
    }
}

impl Default for Hyper {
    fn default() -> Self {
        #[derive(clap::Parser)]
        struct Defaults {
            #[command(flatten)]
            hyper: Hyper,
        }
        <Defaults as clap::Parser>::parse_from(["defaults"]).hyper
    }
}
