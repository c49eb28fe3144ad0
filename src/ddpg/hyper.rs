//! The hyperparameters of the learner and their defaults.

use crate::error::{Error, Result};

crate::settings! {
    /// Every DDPG hyperparameter: what the learner does with each transition and
    /// update. How long a run trains, when it validates, where its episodes start
    /// and when it restarts are the run's schedule (`train::Schedule`), not the
    /// algorithm's. The defaults are `shellflip train`'s (`docs/ddpg.md` explains each).
    pub struct Hyper {
        /// Hidden layer widths of the actor (comma-separated).
        pub actor_hidden: Vec<usize> = vec![64, 64],
        /// Hidden layer widths of the critic (comma-separated).
        pub critic_hidden: Vec<usize> = vec![128, 128],
        /// Adam learning rate of the actor.
        pub actor_lr: f64 = 3e-4,
        /// Adam learning rate of the critic.
        pub critic_lr: f64 = 5e-4,
        /// Discount factor per control step (0.995 at 50 Hz: a 4 s horizon).
        pub gamma: f64 = 0.995,
        /// Soft target update rate τ: target ← τ·online + (1 − τ)·target after every update.
        pub tau: f64 = 0.005,
        /// Transitions per minibatch.
        pub batch_size: usize = 256,
        /// Replay buffer capacity (transitions); the oldest are overwritten.
        pub buffer_size: usize = 200_000,
        /// Environment steps of random (noise-only) actions before learning starts.
        pub warmup_steps: u64 = 5_000,
        /// Environment steps between two updates.
        pub update_every: u64 = 2,
        /// Stationary standard deviation of the Ornstein–Uhlenbeck exploration noise (action units).
        pub noise_std: f64 = 0.5,
        /// Correlation time of the exploration noise (s).
        pub noise_tau_s: f64 = 1.0,
        /// Stationary standard deviation of the noise during warm-up (the action is noise only).
        pub warmup_noise_std: f64 = 0.8,
        /// Roll |φ| (rad) from which the exploration noise fades out as the body nears upright.
        pub noise_fade_from: f64 = 1.6,
        /// Roll |φ| (rad) past which only `noise_upright_std` is left: noisy legs cannot
        /// stand still for the recovered hold, so full noise there would hide the goal.
        pub noise_fade_to: f64 = 2.6,
        /// Standard deviation of the noise once faded (near upright).
        pub noise_upright_std: f64 = 0.05,
        /// Weight of the penalty on the actor's pre-tanh output (mean square) in
        /// its loss: keeps the actor out of tanh's flat tails and, where the
        /// critic has no opinion yet, at a ≈ 0 (straight legs).
        pub pre_tanh_penalty: f64 = 0.0,
        /// Momentum of the batch-norm running statistics.
        pub bn_momentum: f64 = 0.1,
        /// ε of batch normalization.
        pub bn_eps: f64 = 1e-5,
        /// N of the n-step return the critic regresses on:
        /// Σ_{k<m} γᵏ·r_{t+k} + γᵐ·(1 − done)·Q′(s_{t+m}, μ′(s_{t+m})), with
        /// m = min(N, steps to the episode's end). A reward reaches the value of
        /// the state N steps before it in one update instead of N; 1 is DDPG's
        /// one-step target (the default, 3, made every seed of the sweep learn:
        /// `docs/ddpg.md`).
        #[serde(default = "one")]
        pub n_step: u64 = 3,
        /// A second critic (TD3's clipped double-Q, Fujimoto et al. 2018): both
        /// critics regress on one target built from the smaller of their two
        /// target networks' values, against the overestimation the actor exploits.
        /// The actor ascends the first critic.
        #[serde(default)]
        pub twin_critics: bool = false,
        /// Standard deviation of the Gaussian noise added to the target actor's
        /// action in the target (TD3's target policy smoothing; 0: off), so the
        /// critic cannot be exploited at a sharp peak of Q.
        #[serde(default)]
        pub target_noise: f64 = 0.0,
        /// Bound on the magnitude of that noise.
        #[serde(default = "half")]
        pub target_noise_clip: f64 = 0.5,
        /// Critic updates per actor update; the target networks are updated
        /// with the actor (TD3's delayed policy updates; 1: every update).
        #[serde(default = "one")]
        pub policy_delay: u64 = 1,
        /// The joints action mode's exploration: the share of each hip's noise
        /// variance that one process common to the four hips makes (0: each
        /// hip explores alone; 1: the four together, as the 1-D mode's one action).
        #[serde(default, skip_serializing_if = "is_zero")]
        pub hip_noise_shared: f64 = 0.0,
        /// The joints action mode's exploration: the knees' noise as a fraction of the hips'.
        #[serde(default = "unit", skip_serializing_if = "is_unit")]
        pub knee_noise_scale: f64 = 1.0,
    }
}

/// Whether `v` is 0 (a joints-mode setting at its default, left out of JSON).
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Whether `v` is 1 (a joints-mode setting at its default, left out of JSON).
fn is_unit(v: &f64) -> bool {
    *v == 1.0
}

/// Default of [`Hyper::knee_noise_scale`] in files written before it existed.
fn unit() -> f64 {
    1.0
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
    /// A one-line error if the values cannot train: [`ErrorKind::Invalid`]
    /// naming the refused fields (the command line names their flags).
    ///
    /// [`ErrorKind::Invalid`]: crate::error::ErrorKind::Invalid
    pub fn validate(&self) -> Result<()> {
        let bad = |settings: &[&'static str], what: &str| {
            Err(Error::invalid(
                settings,
                format!("invalid hyperparameter: {what}"),
            ))
        };
        // Sizes first: each bounds an allocation or a loop.
        let too_wide = |h: &[usize]| h.len() > 8 || h.iter().any(|&w| w > 4096);
        if too_wide(&self.actor_hidden) || too_wide(&self.critic_hidden) {
            return bad(
                &["actor_hidden", "critic_hidden"],
                "`actor_hidden` and `critic_hidden` may have at most 8 hidden layers of at most 4096 units each",
            );
        }
        if self.warmup_steps > 1_000_000_000 {
            return bad(
                &["warmup_steps"],
                "`warmup_steps` must be at most 1000000000",
            );
        }
        if self.batch_size > 65_536 || self.buffer_size > 10_000_000 {
            return bad(
                &["batch_size", "buffer_size"],
                "`batch_size` must be at most 65536 and `buffer_size` at most 10000000",
            );
        }
        if self.actor_hidden.is_empty() || self.actor_hidden.contains(&0) {
            return bad(
                &["actor_hidden"],
                "`actor_hidden` needs at least one non-zero width",
            );
        }
        if self.critic_hidden.is_empty() || self.critic_hidden.contains(&0) {
            return bad(
                &["critic_hidden"],
                "`critic_hidden` needs at least one non-zero width",
            );
        }
        if self.batch_size < 2 {
            return bad(
                &["batch_size"],
                "`batch_size` must be at least 2 (batch normalization)",
            );
        }
        if self.buffer_size < self.batch_size {
            return bad(
                &["buffer_size", "batch_size"],
                "`buffer_size` must be at least `batch_size`",
            );
        }
        if self.update_every == 0 {
            return bad(&["update_every"], "`update_every` must be at least 1");
        }
        if !(1..=1_000).contains(&self.n_step) || !(1..=1_000).contains(&self.policy_delay) {
            return bad(
                &["n_step", "policy_delay"],
                "`n_step` and `policy_delay` must be in 1..=1000",
            );
        }
        if !(0.0..1.0).contains(&self.gamma) || !(0.0..=1.0).contains(&self.tau) {
            return bad(
                &["gamma", "tau"],
                "`gamma` must be in [0, 1) and `tau` in [0, 1]",
            );
        }
        if self.noise_fade_from.is_nan()
            || self.noise_fade_to.is_nan()
            || self.noise_fade_from >= self.noise_fade_to
        {
            return bad(
                &["noise_fade_from", "noise_fade_to"],
                "`noise_fade_from` must be below `noise_fade_to`",
            );
        }
        let positive = [
            ("actor_lr", self.actor_lr),
            ("critic_lr", self.critic_lr),
            ("noise_tau_s", self.noise_tau_s),
            ("bn_eps", self.bn_eps),
        ];
        if let Some((name, _)) = positive.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return bad(&[name], &format!("`{name}` must be positive and finite"));
        }
        let negative = crate::settings::first_negative(&[
            ("noise_std", self.noise_std),
            ("warmup_noise_std", self.warmup_noise_std),
            ("noise_upright_std", self.noise_upright_std),
            ("pre_tanh_penalty", self.pre_tanh_penalty),
            ("target_noise", self.target_noise),
            ("target_noise_clip", self.target_noise_clip),
            ("bn_momentum", self.bn_momentum),
        ]);
        if let Some(name) = negative {
            return bad(&[name], &format!("`{name}` must be finite and at least 0"));
        }
        if !(0.0..=1.0).contains(&self.hip_noise_shared) {
            return bad(
                &["hip_noise_shared"],
                "`hip_noise_shared` must be in [0, 1]",
            );
        }
        if !(0.0..=10.0).contains(&self.knee_noise_scale) {
            return bad(
                &["knee_noise_scale"],
                "`knee_noise_scale` must be in [0, 10]",
            );
        }
        Ok(())
    }
}
