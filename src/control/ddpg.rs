//! DDPG (Lillicrap et al. 2016; the paper's section 3) in libtorch through tch.
//!
//! Read top to bottom: the hyperparameters ([`Hyper`]), the input features,
//! the two networks ([`Net`]), Adam, the replay buffer, the exploration noise,
//! then [`Agent`]: one training episode ([`Agent::episode`], Algorithm 1) and
//! one update ([`Agent::update`]: critic loss → actor loss → soft target
//! update). [`Policy`] is the trained actor as plain `f32`s, for acting without
//! allocating and for evaluation threads (tch tensors are not `Sync`).
//! Checkpoints ([`Agent::save`], [`Agent::load`]) hold everything needed to
//! resume exactly. Design choices and deviations from the paper: `docs/ddpg.md`.

use super::Controller;
use crate::env::{Env, Observation};
use crate::error::{Context, Error, Result};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::Path;
use tch::{Kind, Tensor};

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
fn one() -> u64 {
    1
}

/// Default of [`Hyper::target_noise_clip`] in files written before it existed.
fn half() -> f64 {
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
        if self.eval_episodes > crate::rundir::MAX_EPISODES || self.reference_episodes > 1_000 {
            return bad(
                "--eval-episodes must be at most 10000 and --reference-episodes at most 1000",
            );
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
        if !(self.noise_fade_from < self.noise_fade_to) {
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

    /// The exploration noise's standard deviation at roll `phi`: `std` up to
    /// `noise_fade_from`, falling linearly to `noise_upright_std` at `noise_fade_to`.
    pub fn noise_scale(&self, std: f64, phi: f64) -> f64 {
        let w = ((crate::env::wrap_pi(phi).abs() - self.noise_fade_from)
            / (self.noise_fade_to - self.noise_fade_from))
            .clamp(0.0, 1.0);
        std + (self.noise_upright_std.min(std) - std) * w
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

/// Length of [`features`].
pub const FEAT_DIM: usize = 8;

/// What the networks see: the observation with φ as (sin φ, cos φ), since φ
/// wraps at ±π exactly where the robot stands up.
/// Order: x, ẋ, θ, θ̇, sin φ, cos φ, φ̇, f.
pub fn features(obs: &Observation) -> [f32; FEAT_DIM] {
    [
        obs.x as f32,
        obs.x_dot as f32,
        obs.theta as f32,
        obs.theta_dot as f32,
        obs.phi.sin() as f32,
        obs.phi.cos() as f32,
        obs.phi_dot as f32,
        obs.contact_force as f32,
    ]
}

/// Which of the two networks a [`Net`] is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Role {
    /// μ(s): features → batch norm → ReLU layers → tanh, one action in [−1, 1].
    Actor,
    /// Q(s, a): features → batch norm, then the action appended → ReLU layers → linear.
    Critic,
}

/// An MLP with batch normalization of its state input. Its trainable numbers
/// live in ONE leaf tensor (so Adam and the soft update are a few whole-tensor
/// operations), laid out as `bn.weight`, `bn.bias`, `l0.weight`, `l0.bias`,
/// `l1.weight` … (the last layer is the output); the running statistics are
/// `bn.running_mean` then `bn.running_var` in a second tensor.
pub struct Net {
    pub role: Role,
    params: Tensor,
    stats: Tensor,
    /// Name, shape and offset into `params` of each trainable tensor.
    layout: Vec<(String, Vec<i64>, i64)>,
}

/// Names of the two halves of [`Net`]'s running statistics.
const STATS: [&str; 2] = ["bn.running_mean", "bn.running_var"];

impl Net {
    /// A freshly initialized network: PyTorch's default uniform ±1/√fan_in for
    /// the hidden layers, ±3·10⁻³ for the output layer (Lillicrap et al.),
    /// batch norm as identity, all drawn from `rng`.
    pub fn new(role: Role, hidden: &[usize], rng: &mut Rng) -> Net {
        let f = FEAT_DIM as i64;
        let mut layout = vec![
            ("bn.weight".to_string(), vec![f], 0),
            ("bn.bias".to_string(), vec![f], f),
        ];
        let mut values: Vec<f32> = [vec![1.0; FEAT_DIM], vec![0.0; FEAT_DIM]].concat();
        let mut n_in = FEAT_DIM + usize::from(role == Role::Critic);
        let widths: Vec<usize> = hidden.iter().copied().chain([1]).collect();
        for (i, &n_out) in widths.iter().enumerate() {
            let bound = if i + 1 == widths.len() {
                3e-3
            } else {
                1.0 / (n_in as f64).sqrt()
            };
            layout.push((
                format!("l{i}.weight"),
                vec![n_out as i64, n_in as i64],
                values.len() as i64,
            ));
            values.extend((0..n_out * n_in).map(|_| rng.range(-bound, bound) as f32));
            layout.push((
                format!("l{i}.bias"),
                vec![n_out as i64],
                values.len() as i64,
            ));
            values.extend((0..n_out).map(|_| rng.range(-bound, bound) as f32));
            n_in = n_out;
        }
        let stats: Vec<f32> = [vec![0.0; FEAT_DIM], vec![1.0; FEAT_DIM]].concat();
        Net {
            role,
            params: Tensor::from_slice(&values).set_requires_grad(true),
            stats: Tensor::from_slice(&stats),
            layout,
        }
    }

    /// Trainable numbers in the network.
    pub fn num_params(&self) -> usize {
        self.params.numel()
    }

    /// Trainable tensor `i` of the layout, as a view (gradients flow to `params`).
    fn part(&self, i: usize) -> Tensor {
        let (_, shape, off) = &self.layout[i];
        self.params
            .narrow(0, *off, shape.iter().product())
            .view(shape.as_slice())
    }

    /// Every tensor by name (views; the running statistics after `bn.bias`),
    /// for checkpoints and export.
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let f = FEAT_DIM as i64;
        let mut out: Vec<(String, Tensor)> = (0..self.layout.len())
            .map(|i| (self.layout[i].0.clone(), self.part(i).detach()))
            .collect();
        out.insert(2, (STATS[0].into(), self.stats.narrow(0, 0, f)));
        out.insert(3, (STATS[1].into(), self.stats.narrow(0, f, f)));
        out
    }

    /// The network's output for a batch of features `s` [n, FEAT_DIM] (and
    /// actions `a` [n, 1] for the critic). `train` uses the batch's statistics
    /// and updates the running ones; otherwise the running ones are used, so
    /// each row's output depends on that row alone.
    pub fn forward(&self, s: &Tensor, a: Option<&Tensor>, train: bool, hyper: &Hyper) -> Tensor {
        let out = self.last_linear(s, a, train, hyper);
        match self.role {
            Role::Actor => out.tanh(),
            Role::Critic => out,
        }
    }

    /// [`Net::forward`] without the actor's final tanh.
    pub fn last_linear(
        &self,
        s: &Tensor,
        a: Option<&Tensor>,
        train: bool,
        hyper: &Hyper,
    ) -> Tensor {
        let f = FEAT_DIM as i64;
        let (mean, var) = (self.stats.narrow(0, 0, f), self.stats.narrow(0, f, f));
        let mut h = s.batch_norm(
            Some(&self.part(0)),
            Some(&self.part(1)),
            Some(&mean),
            Some(&var),
            train,
            hyper.bn_momentum,
            hyper.bn_eps,
            false,
        );
        if let (Role::Critic, Some(a)) = (self.role, a) {
            h = Tensor::cat(&[&h, a], 1);
        }
        let layers = (self.layout.len() - 2) / 2;
        for l in 0..layers {
            h = h.linear(&self.part(2 + 2 * l), Some(self.part(3 + 2 * l)));
            if l + 1 < layers {
                h = h.relu();
            }
        }
        h
    }

    /// A copy with its own storage and no gradient (for the target networks).
    pub fn detached_copy(&self) -> Net {
        Net {
            role: self.role,
            params: self.params.detach().copy(),
            stats: self.stats.copy(),
            layout: self.layout.clone(),
        }
    }

    /// Polyak averaging, running statistics included: self ← τ·src + (1 − τ)·self.
    pub fn soft_update(&mut self, src: &Net, tau: f64) {
        tch::no_grad(|| {
            let _ = self.params.lerp_(&src.params, tau);
            let _ = self.stats.lerp_(&src.stats, tau);
        });
    }
}

/// Adam (Kingma & Ba, PyTorch's formulation) on a network's one parameter
/// tensor, written out so that its moments can be checkpointed.
pub struct Adam {
    lr: f64,
    m: Tensor,
    v: Tensor,
    /// Updates made so far (for the bias correction).
    t: i64,
}

const ADAM_BETA1: f64 = 0.9;
const ADAM_BETA2: f64 = 0.999;
const ADAM_EPS: f64 = 1e-8;

impl Adam {
    /// Zeroed moments for `net`.
    pub fn new(net: &Net, lr: f64) -> Adam {
        Adam {
            lr,
            m: net.params.detach().zeros_like(),
            v: net.params.detach().zeros_like(),
            t: 0,
        }
    }

    /// Clears the gradient of `net`.
    pub fn zero_grad(net: &Net) {
        let mut g = net.params.grad();
        if g.defined() {
            let _ = g.zero_();
        }
    }

    /// One Adam step on `net` with its current gradient.
    pub fn step(&mut self, net: &Net) {
        self.t += 1;
        let bc1 = 1.0 - ADAM_BETA1.powi(self.t as i32);
        let bc2 = 1.0 - ADAM_BETA2.powi(self.t as i32);
        tch::no_grad(|| {
            let g = net.params.grad();
            let _ = self.m.lerp_(&g, 1.0 - ADAM_BETA1);
            let _ = self
                .v
                .g_mul_scalar_(ADAM_BETA2)
                .addcmul_(&g, &(&g * (1.0 - ADAM_BETA2)));
            let denom = (&self.v / bc2).sqrt() + ADAM_EPS;
            let _ = net
                .params
                .shallow_clone()
                .addcdiv_(&(&self.m * (-self.lr / bc1)), &denom);
        });
    }
}

/// The replay buffer: a ring of transitions in arrays allocated once. A
/// transition is (s_t, a_t, R, s_{t+m}, done, γᵐ): with n-step returns
/// ([`Hyper::n_step`]) R = Σ_{k<m} γᵏ·r_{t+k} is the discounted reward of m
/// steps and s_{t+m} the state to bootstrap from (m = 1: one-step DDPG).
pub struct Replay {
    capacity: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next_obs: Vec<f32>,
    /// 1 where the transition ended in a recovery (no bootstrapping past it).
    done: Vec<f32>,
    /// γᵐ: the discount of the bootstrapped value, m the transition's steps.
    discount: Vec<f32>,
}

impl Replay {
    pub fn new(capacity: usize) -> Replay {
        Replay {
            capacity,
            len: 0,
            next: 0,
            obs: vec![0.0; capacity * FEAT_DIM],
            act: vec![0.0; capacity],
            rew: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * FEAT_DIM],
            done: vec![0.0; capacity],
            discount: vec![0.0; capacity],
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores one transition, overwriting the oldest when full: return `r`
    /// of the steps from `s`, then `s2` and `done` where they ended, `discount`
    /// = γᵐ for m steps.
    pub fn push(
        &mut self,
        s: &[f32; FEAT_DIM],
        a: f32,
        r: f32,
        s2: &[f32; FEAT_DIM],
        done: bool,
        discount: f32,
    ) {
        let i = self.next;
        self.obs[i * FEAT_DIM..(i + 1) * FEAT_DIM].copy_from_slice(s);
        self.next_obs[i * FEAT_DIM..(i + 1) * FEAT_DIM].copy_from_slice(s2);
        self.act[i] = a;
        self.rew[i] = r;
        self.done[i] = f32::from(u8::from(done));
        self.discount[i] = discount;
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Fills `b` with a uniform sample (with replacement) drawn from `rng`.
    fn sample(&self, rng: &mut Rng, b: &mut Minibatch) {
        for k in 0..b.act.len() {
            let i = rng.below(self.len);
            b.obs[k * FEAT_DIM..(k + 1) * FEAT_DIM]
                .copy_from_slice(&self.obs[i * FEAT_DIM..(i + 1) * FEAT_DIM]);
            b.next_obs[k * FEAT_DIM..(k + 1) * FEAT_DIM]
                .copy_from_slice(&self.next_obs[i * FEAT_DIM..(i + 1) * FEAT_DIM]);
            b.act[k] = self.act[i];
            b.rew[k] = self.rew[i];
            b.boot[k] = (1.0 - self.done[i]) * self.discount[i];
        }
    }
}

/// The steps of the current episode whose n-step transitions still wait for
/// later rewards: (s, a, r) of at most [`Hyper::n_step`] steps, oldest first.
/// Always empty between episodes (so never in a checkpoint).
pub type Window = std::collections::VecDeque<([f32; FEAT_DIM], f32, f64)>;

/// Moves the oldest step of `window` into `replay` as an n-step transition
/// over every step in the window: return Σ γᵏ·r_k, bootstrapped (unless
/// `done`) from `s_end`, the state after the window's last step, with γᵐ.
fn store_oldest(
    replay: &mut Replay,
    window: &mut Window,
    gamma: f64,
    s_end: &[f32; FEAT_DIM],
    done: bool,
) {
    let m = window.len();
    // Horner from the last reward back, so a one-step window stores r itself.
    let ret = window
        .iter()
        .rev()
        .skip(1)
        .fold(window[m - 1].2, |acc, step| step.2 + gamma * acc);
    if let Some((s, a, _)) = window.pop_front() {
        replay.push(&s, a, ret as f32, s_end, done, gamma.powi(m as i32) as f32);
    }
}

/// How an episode stands after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum End {
    /// It goes on.
    Running,
    /// It recovered: no bootstrapping past it (its bonus is the last reward).
    Terminated,
    /// It hit the time limit (or physics went unstable): the value of the
    /// state it stopped in is bootstrapped.
    Truncated,
}

/// Adds the step `step` = (s, a, r) that led to `s2` to `window` and moves
/// into `replay` every n-step transition it completes: the oldest step's once
/// the window holds `n_step` steps, every pending one when the episode ends
/// here (`end`). `step` is `None` for an unstable step, which is not data:
/// the episode ends at `s2`, the state before it.
pub fn record_step(
    replay: &mut Replay,
    window: &mut Window,
    h: &Hyper,
    step: Option<([f32; FEAT_DIM], f32, f64)>,
    s2: &[f32; FEAT_DIM],
    end: End,
) {
    window.extend(step);
    if end != End::Running {
        while !window.is_empty() {
            store_oldest(replay, window, h.gamma, s2, end == End::Terminated);
        }
    } else if window.len() as u64 >= h.n_step {
        store_oldest(replay, window, h.gamma, s2, false);
    }
}

/// One minibatch, in buffers allocated once.
struct Minibatch {
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next_obs: Vec<f32>,
    /// γᵐ·(1 − done): the weight of Q′ at the transition's end in the target.
    boot: Vec<f32>,
    /// The clipped target-policy noise of each row (TD3's smoothing).
    target_noise: Vec<f32>,
}

impl Minibatch {
    fn new(n: usize) -> Minibatch {
        Minibatch {
            obs: vec![0.0; n * FEAT_DIM],
            act: vec![0.0; n],
            rew: vec![0.0; n],
            next_obs: vec![0.0; n * FEAT_DIM],
            boot: vec![0.0; n],
            target_noise: vec![0.0; n],
        }
    }
}

/// Ornstein–Uhlenbeck noise, discretized at the control period: a random walk
/// pulled back to 0 with correlation time `tau_s`, stationary std `std`.
/// Temporally correlated noise moves the position-servoed legs; white noise at
/// 50 Hz would be averaged away by the servo.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OuNoise {
    state: f64,
}

impl OuNoise {
    /// The next value: exact discretization of the OU process over `dt`.
    pub fn sample(&mut self, rng: &mut Rng, std: f64, tau_s: f64, dt: f64) -> f64 {
        let decay = (-dt / tau_s).exp();
        self.state = decay * self.state + std * (1.0 - decay * decay).sqrt() * rng.normal();
        self.state
    }

    pub fn reset(&mut self) {
        self.state = 0.0;
    }
}

/// The trained actor as plain numbers: a forward pass without libtorch and
/// without allocating, shareable across threads. Batch norm uses the running
/// statistics (eval mode).
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// The actor's parameters, in [`Net`]'s layout.
    params: Vec<f32>,
    /// Running mean then running variance.
    stats: Vec<f32>,
    /// Batch norm folded into one scale and shift per feature.
    bn_scale: [f32; FEAT_DIM],
    bn_shift: [f32; FEAT_DIM],
    /// (weight offset, bias offset, inputs, outputs) per layer.
    layers: Vec<(usize, usize, usize, usize)>,
    eps: f32,
    h: Vec<f32>,
    h2: Vec<f32>,
}

impl Policy {
    /// A mirror of `actor` (allocates; [`Policy::sync`] refreshes it in place).
    pub fn from_actor(actor: &Net, eps: f64) -> Result<Policy> {
        let mut layers = Vec::new();
        let mut width = FEAT_DIM;
        for pair in actor.layout[2..].chunks(2) {
            let (out, inp) = (pair[0].1[0] as usize, pair[0].1[1] as usize);
            width = width.max(out);
            layers.push((pair[0].2 as usize, pair[1].2 as usize, inp, out));
        }
        let mut p = Policy {
            params: vec![0.0; actor.num_params()],
            stats: vec![0.0; 2 * FEAT_DIM],
            bn_scale: [0.0; FEAT_DIM],
            bn_shift: [0.0; FEAT_DIM],
            layers,
            eps: eps as f32,
            h: vec![0.0; width],
            h2: vec![0.0; width],
        };
        p.sync(actor)?;
        Ok(p)
    }

    /// Copies `actor`'s current numbers in (no allocation).
    pub fn sync(&mut self, actor: &Net) -> Result<()> {
        let n = self.params.len();
        actor.params.f_copy_data(&mut self.params, n)?;
        actor.stats.f_copy_data(&mut self.stats, 2 * FEAT_DIM)?;
        for i in 0..FEAT_DIM {
            let inv = 1.0 / (self.stats[FEAT_DIM + i] + self.eps).sqrt();
            self.bn_scale[i] = self.params[i] * inv;
            self.bn_shift[i] = self.params[FEAT_DIM + i] - self.stats[i] * self.bn_scale[i];
        }
        Ok(())
    }

    /// μ(s) ∈ [−1, 1] for features `s`.
    pub fn act_features(&mut self, s: &[f32; FEAT_DIM]) -> f64 {
        for (((h, x), scale), shift) in self
            .h
            .iter_mut()
            .zip(s)
            .zip(&self.bn_scale)
            .zip(&self.bn_shift)
        {
            *h = x * scale + shift;
        }
        let last = self.layers.len() - 1;
        for (l, &(w, b, inp, out)) in self.layers.iter().enumerate() {
            for o in 0..out {
                let row = &self.params[w + o * inp..w + (o + 1) * inp];
                let mut acc = self.params[b + o];
                for (wi, hi) in row.iter().zip(&self.h[..inp]) {
                    acc += wi * hi;
                }
                self.h2[o] = if l < last { acc.max(0.0) } else { acc };
            }
            std::mem::swap(&mut self.h, &mut self.h2);
        }
        f64::from(self.h[0].tanh())
    }

    /// [`Policy::load`], refusing a checkpoint whose hyperparameters (up to
    /// the training length) are not `hyper`, its run's `config.json`.
    pub fn load_for(path: &Path, hyper: &Hyper) -> Result<Policy> {
        let ck = Checkpoint::read(path)?;
        if !hyper.same_but_steps(&ck.header.hyper) {
            return Err(Error::new(format!(
                "checkpoint {}: its network or hyperparameters differ from the run's config.json",
                path.display()
            )));
        }
        let actor = ck
            .net(ck.policy_prefix(), Role::Actor, &hyper.actor_hidden)
            .context(format!("checkpoint {}", path.display()))?;
        Policy::from_actor(&actor, hyper.bn_eps)
    }

    /// The run's policy from the checkpoint at `path`: the best validated
    /// actor if the run evaluated one, else the current actor.
    pub fn load(path: &Path) -> Result<Policy> {
        let ck = Checkpoint::read(path)?;
        let hyper = ck.header.hyper.clone();
        let actor = ck
            .net(ck.policy_prefix(), Role::Actor, &hyper.actor_hidden)
            .context(format!("checkpoint {}", path.display()))?;
        Policy::from_actor(&actor, hyper.bn_eps)
    }
}

/// The trained policy as a [`Controller`] (`eval --controller ddpg --policy DIR`).
pub struct Ddpg {
    policy: Policy,
}

impl Ddpg {
    pub fn new(policy: Policy) -> Ddpg {
        Ddpg { policy }
    }
}

impl Controller for Ddpg {
    fn name(&self) -> &'static str {
        "ddpg"
    }

    fn reset(&mut self) {}

    fn act(&mut self, obs: &Observation, _dt: f64) -> f64 {
        self.policy.act_features(&features(obs))
    }
}

/// The seed of restart number `restart` (1, 2, …) of the run seeded `run_seed`.
pub fn restart_seed(run_seed: u64, restart: u64) -> u64 {
    Rng::derive(run_seed, 100 + restart).next_u64()
}

/// What one training episode did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeStats {
    /// Undiscounted return.
    pub ret: f64,
    /// Control steps taken.
    pub length: usize,
    pub recovered: bool,
    /// Physics went unstable (the last step was not stored).
    pub unstable: bool,
    /// Mean losses over the episode's updates (the actor's over those that
    /// updated it; NaN without any).
    pub critic_loss: f64,
    pub actor_loss: f64,
}

/// Counters that, with the networks, optimizers, buffer and RNG, are the training state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Counters {
    pub env_steps: u64,
    pub episodes: u64,
    pub updates: u64,
    /// Restarts made so far (see `Hyper::restart_after`).
    #[serde(default)]
    pub restarts: u64,
    /// Env steps at which the current attempt began (0 for the first).
    #[serde(default)]
    pub attempt_start: u64,
}

/// TD3's second critic ([`Hyper::twin_critics`]): network, target, optimizer.
pub struct SecondCritic {
    pub net: Net,
    target: Net,
    opt: Adam,
}

/// The DDPG learner: networks, targets, optimizers, replay, noise, RNG.
pub struct Agent {
    pub hyper: Hyper,
    pub actor: Net,
    pub critic: Net,
    target_actor: Net,
    target_critic: Net,
    actor_opt: Adam,
    critic_opt: Adam,
    /// The second critic with `--twin-critics`.
    pub critic2: Option<SecondCritic>,
    replay: Replay,
    rng: Rng,
    noise: OuNoise,
    policy: Policy,
    batch: Minibatch,
    /// The actor that did best in validation so far (the run's policy).
    best: Option<Net>,
    pub counters: Counters,
}

impl Agent {
    /// A fresh agent; all randomness (initial weights, noise, minibatches,
    /// exploring starts) comes from `seed`.
    pub fn new(hyper: Hyper, seed: u64) -> Result<Agent> {
        hyper.validate()?;
        let mut init = Rng::derive(seed, 1);
        let actor = Net::new(Role::Actor, &hyper.actor_hidden, &mut init);
        let critic = Net::new(Role::Critic, &hyper.critic_hidden, &mut init);
        let critic2 = hyper.twin_critics.then(|| {
            let net = Net::new(Role::Critic, &hyper.critic_hidden, &mut init);
            SecondCritic {
                target: net.detached_copy(),
                opt: Adam::new(&net, hyper.critic_lr),
                net,
            }
        });
        let policy = Policy::from_actor(&actor, hyper.bn_eps)?;
        Ok(Agent {
            critic2,
            target_actor: actor.detached_copy(),
            target_critic: critic.detached_copy(),
            actor_opt: Adam::new(&actor, hyper.actor_lr),
            critic_opt: Adam::new(&critic, hyper.critic_lr),
            replay: Replay::new(hyper.buffer_size),
            rng: Rng::derive(seed, 2),
            noise: OuNoise { state: 0.0 },
            batch: Minibatch::new(hyper.batch_size),
            policy,
            actor,
            critic,
            hyper,
            best: None,
            counters: Counters::default(),
        })
    }

    /// Starts the run afresh (see `Hyper::restart_after`): a new agent from
    /// the seed that [`restart_seed`] derives from `run_seed` and the
    /// restart's number, keeping only the counters (the step budget is
    /// shared) and the best validated actor (the run's policy so far).
    pub fn restart(&mut self, run_seed: u64) -> Result<()> {
        let mut counters = self.counters;
        counters.restarts += 1;
        counters.attempt_start = counters.env_steps;
        let best = self.best.take();
        *self = Agent::new(
            self.hyper.clone(),
            restart_seed(run_seed, counters.restarts),
        )?;
        self.counters = counters;
        self.best = best;
        Ok(())
    }

    /// The current actor as a thread-shareable policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Keeps the current actor as the run's policy.
    pub fn keep_as_best(&mut self) {
        self.best = Some(self.actor.detached_copy());
    }

    /// The run's policy: the best validated actor, else the current one.
    pub fn best_policy(&self) -> Result<Policy> {
        Policy::from_actor(self.best.as_ref().unwrap_or(&self.actor), self.hyper.bn_eps)
    }

    /// Draws from the agent's RNG (exploring starts, episode seeds), so that
    /// every random choice of a run is in its checkpoint.
    pub fn rng(&mut self) -> &mut Rng {
        &mut self.rng
    }

    /// Algorithm 1 for one episode on `env` from reset seed `seed`: act with
    /// noise, store (s, a, r, s′, terminal) — as n-step transitions, each once
    /// its n steps or the episode are over —, update every `update_every`
    /// steps once the warm-up is over. `reset` starts the episode.
    pub fn episode(
        &mut self,
        env: &mut Env<'_>,
        reset: impl FnOnce(&mut Env<'_>) -> Result<Observation>,
    ) -> Result<EpisodeStats> {
        let h = self.hyper.clone();
        let dt = env.dt();
        let mut stats = EpisodeStats::default();
        let (mut closs, mut aloss, mut n_upd, mut n_act) = (0.0, 0.0, 0usize, 0usize);
        let mut window = Window::with_capacity(h.n_step as usize);
        let mut obs = reset(env)?;
        let mut s = features(&obs);
        self.noise.reset();
        loop {
            let warm = self.counters.env_steps - self.counters.attempt_start < h.warmup_steps;
            let std = if warm {
                h.warmup_noise_std
            } else {
                h.noise_std
            };
            let noise = h.noise_scale(std, obs.phi)
                * self.noise.sample(&mut self.rng, 1.0, h.noise_tau_s, dt);
            let a = if warm {
                noise
            } else {
                self.policy.act_features(&s) + noise
            }
            .clamp(-1.0, 1.0);
            let step = env.step(a)?;
            self.counters.env_steps += 1;
            stats.length += 1;
            if step.info.unstable {
                // Unstable physics is not data: this step is not stored, and
                // the steps before it bootstrap from the last stable state.
                record_step(&mut self.replay, &mut window, &h, None, &s, End::Truncated);
                stats.unstable = true;
                break;
            }
            let s2 = features(&step.obs);
            let end = if step.terminated {
                End::Terminated
            } else if step.truncated {
                End::Truncated
            } else {
                End::Running
            };
            let this = (s, a as f32, step.reward);
            record_step(&mut self.replay, &mut window, &h, Some(this), &s2, end);
            stats.ret += step.reward;
            if !warm
                && self.counters.env_steps.is_multiple_of(h.update_every)
                && self.replay.len() >= h.batch_size
            {
                let (c, a) = self.update()?;
                closs += c;
                n_upd += 1;
                if let Some(a) = a {
                    aloss += a;
                    n_act += 1;
                }
                self.policy.sync(&self.actor)?;
            }
            if step.terminated || step.truncated {
                stats.recovered = step.terminated;
                break;
            }
            // Easy to overlook: the next state becomes the current one.
            s = s2;
            obs = step.obs;
        }
        self.counters.episodes += 1;
        stats.critic_loss = if n_upd > 0 {
            closs / n_upd as f64
        } else {
            f64::NAN
        };
        stats.actor_loss = if n_act > 0 {
            aloss / n_act as f64
        } else {
            f64::NAN
        };
        Ok(stats)
    }

    /// One DDPG update on a minibatch (with TD3's options if set); returns
    /// the critic loss (summed over both critics with `--twin-critics`) and
    /// the actor loss if the actor was updated (every `policy_delay` updates).
    pub fn update(&mut self) -> Result<(f64, Option<f64>)> {
        let h = &self.hyper;
        let n = h.batch_size as i64;
        self.replay.sample(&mut self.rng, &mut self.batch);
        if h.target_noise > 0.0 {
            for e in &mut self.batch.target_noise {
                let x = h.target_noise * self.rng.normal();
                *e = x.clamp(-h.target_noise_clip, h.target_noise_clip) as f32;
            }
        }
        let b = &self.batch;
        let s = Tensor::f_from_slice(&b.obs)?.view([n, FEAT_DIM as i64]);
        let a = Tensor::f_from_slice(&b.act)?.view([n, 1]);
        let r = Tensor::f_from_slice(&b.rew)?.view([n, 1]);
        let s2 = Tensor::f_from_slice(&b.next_obs)?.view([n, FEAT_DIM as i64]);
        let boot = Tensor::f_from_slice(&b.boot)?.view([n, 1]);

        // 1. Critic(s): regress Q(s, a) on the n-step target
        //    y = R + γᵐ·(1 − done)·Q′(s′, a′), a′ = μ′(s′) (+ clipped noise),
        //    Q′ the smaller of the two target critics with `--twin-critics`.
        let y = tch::no_grad(|| -> Result<Tensor> {
            let mut a2 = self.target_actor.forward(&s2, None, false, h);
            if h.target_noise > 0.0 {
                let eps = Tensor::f_from_slice(&b.target_noise)?.view([n, 1]);
                a2 = (a2 + eps).clamp(-1.0, 1.0);
            }
            let mut q2 = self.target_critic.forward(&s2, Some(&a2), false, h);
            if let Some(c2) = &self.critic2 {
                q2 = q2.minimum(&c2.target.forward(&s2, Some(&a2), false, h));
            }
            Ok(&r + boot * q2)
        })?;
        let mse = |q: &Net| {
            (q.forward(&s, Some(&a), true, h) - &y)
                .square()
                .mean(Kind::Float)
        };
        let mut critic_loss = mse(&self.critic);
        Adam::zero_grad(&self.critic);
        if let Some(c2) = &self.critic2 {
            critic_loss = critic_loss + mse(&c2.net);
            Adam::zero_grad(&c2.net);
        }
        critic_loss.f_backward()?;
        self.critic_opt.step(&self.critic);
        if let Some(c2) = &mut self.critic2 {
            c2.opt.step(&c2.net);
        }
        let critic_loss = critic_loss.f_double_value(&[])?;
        let delayed = !self.counters.updates.is_multiple_of(h.policy_delay);
        self.counters.updates += 1;
        if delayed {
            return Ok((critic_loss, None));
        }

        // 2. Actor, every `policy_delay` critic updates (TD3 lets the critic
        //    settle first): ascend Q(s, μ(s)) through a fixed critic (no gradient to
        //    its weights; batch norm on its running statistics), plus the
        //    optional penalty on μ's pre-tanh output.
        let _ = self.critic.params.set_requires_grad(false);
        let pre = self.actor.last_linear(&s, None, true, h);
        let actor_loss = -self
            .critic
            .forward(&s, Some(&pre.tanh()), false, h)
            .mean(Kind::Float)
            + pre.square().mean(Kind::Float) * h.pre_tanh_penalty;
        Adam::zero_grad(&self.actor);
        actor_loss.f_backward()?;
        let _ = self.critic.params.set_requires_grad(true);
        self.actor_opt.step(&self.actor);

        // 3. Targets trail the online networks (with the actor's cadence).
        self.target_actor.soft_update(&self.actor, h.tau);
        self.target_critic.soft_update(&self.critic, h.tau);
        if let Some(c2) = &mut self.critic2 {
            c2.target.soft_update(&c2.net, h.tau);
        }
        Ok((critic_loss, Some(actor_loss.f_double_value(&[])?)))
    }

    /// Writes the whole training state to `path` atomically (temporary file,
    /// then rename); `extra` is stored alongside (the caller's history).
    pub fn save(&self, path: &Path, extra: &serde_json::Value) -> Result<()> {
        let mut tensors: Vec<(String, Vec<i64>, Vec<f32>)> = Vec::new();
        let mut net = |prefix: &str, net: &Net| -> Result<()> {
            for (name, t) in net.named() {
                tensors.push((format!("{prefix}.{name}"), t.size(), to_vec(&t)?));
            }
            Ok(())
        };
        net("actor", &self.actor)?;
        net("critic", &self.critic)?;
        net("target_actor", &self.target_actor)?;
        net("target_critic", &self.target_critic)?;
        if let Some(c2) = &self.critic2 {
            net("critic2", &c2.net)?;
            net("target_critic2", &c2.target)?;
        }
        if let Some(best) = &self.best {
            net("best_actor", best)?;
        }
        let mut opts = vec![
            ("actor_adam", &self.actor_opt),
            ("critic_adam", &self.critic_opt),
        ];
        if let Some(c2) = &self.critic2 {
            opts.push(("critic2_adam", &c2.opt));
        }
        for (prefix, opt) in opts {
            tensors.push((format!("{prefix}.m"), opt.m.size(), to_vec(&opt.m)?));
            tensors.push((format!("{prefix}.v"), opt.v.size(), to_vec(&opt.v)?));
        }
        let rp = &self.replay;
        let (n, d) = (rp.len as i64, FEAT_DIM as i64);
        let rows = |v: &[f32], w: usize| v[..rp.len * w].to_vec();
        tensors.push(("replay.obs".into(), vec![n, d], rows(&rp.obs, FEAT_DIM)));
        tensors.push(("replay.act".into(), vec![n], rows(&rp.act, 1)));
        tensors.push(("replay.rew".into(), vec![n], rows(&rp.rew, 1)));
        tensors.push((
            "replay.next_obs".into(),
            vec![n, d],
            rows(&rp.next_obs, FEAT_DIM),
        ));
        tensors.push(("replay.done".into(), vec![n], rows(&rp.done, 1)));
        if self.hyper.n_step > 1 {
            // With one-step returns every discount is γ: not stored.
            tensors.push(("replay.discount".into(), vec![n], rows(&rp.discount, 1)));
        }
        let header = Header {
            hyper: self.hyper.clone(),
            counters: self.counters,
            rng: self.rng.clone(),
            noise: self.noise,
            actor_adam_t: self.actor_opt.t,
            critic_adam_t: self.critic_opt.t,
            critic2_adam_t: self.critic2.as_ref().map(|c2| c2.opt.t),
            replay_next: rp.next,
            tensors: tensors
                .iter()
                .map(|(n, s, _)| (n.clone(), s.clone()))
                .collect(),
            extra: extra.clone(),
        };
        Checkpoint::write(path, &header, tensors.iter().map(|(_, _, v)| v.as_slice()))
    }

    /// Restores an agent saved by [`Agent::save`]; returns it and the `extra`.
    /// `hyper` (from the run's config.json) must match the checkpoint's.
    pub fn load(path: &Path, hyper: &Hyper) -> Result<(Agent, serde_json::Value)> {
        let ck = Checkpoint::read(path)?;
        let what = || format!("checkpoint {}", path.display());
        if !hyper.same_but_steps(&ck.header.hyper) {
            return Err(Error::new(format!(
                "{}: its hyperparameters differ from the run's config.json",
                what()
            )));
        }
        let mut agent = Agent::new(hyper.clone(), 0)?;
        for (prefix, role, hidden) in [
            ("actor", Role::Actor, &hyper.actor_hidden),
            ("critic", Role::Critic, &hyper.critic_hidden),
            ("target_actor", Role::Actor, &hyper.actor_hidden),
            ("target_critic", Role::Critic, &hyper.critic_hidden),
        ] {
            let net = ck.net(prefix, role, hidden).context(what())?;
            match prefix {
                "actor" => agent.actor = net,
                "critic" => agent.critic = net,
                "target_actor" => agent.target_actor = net.detached_copy(),
                _ => agent.target_critic = net.detached_copy(),
            }
        }
        if let Some(c2) = &mut agent.critic2 {
            c2.net = ck
                .net("critic2", Role::Critic, &hyper.critic_hidden)
                .context(what())?;
            c2.target = ck
                .net("target_critic2", Role::Critic, &hyper.critic_hidden)
                .context(what())?
                .detached_copy();
            let shape = c2.opt.m.size();
            c2.opt.m = ck.tensor("critic2_adam.m", &shape).context(what())?;
            c2.opt.v = ck.tensor("critic2_adam.v", &shape).context(what())?;
            c2.opt.t = ck.header.critic2_adam_t.ok_or_else(|| {
                Error::new(format!(
                    "{}: corrupt (no Adam step count of critic2)",
                    what()
                ))
            })?;
        }
        if ck.index("best_actor.l0.weight").is_ok() {
            agent.best = Some(
                ck.net("best_actor", Role::Actor, &hyper.actor_hidden)
                    .context(what())?
                    .detached_copy(),
            );
        }
        for (prefix, opt) in [
            ("actor_adam", &mut agent.actor_opt),
            ("critic_adam", &mut agent.critic_opt),
        ] {
            let shape = opt.m.size();
            opt.m = ck.tensor(&format!("{prefix}.m"), &shape).context(what())?;
            opt.v = ck.tensor(&format!("{prefix}.v"), &shape).context(what())?;
        }
        agent.actor_opt.t = ck.header.actor_adam_t;
        agent.critic_opt.t = ck.header.critic_adam_t;
        let n = ck
            .shape("replay.act")
            .context(what())?
            .first()
            .copied()
            .unwrap_or(-1);
        if n < 0 || n as usize > hyper.buffer_size || ck.header.replay_next >= hyper.buffer_size {
            return Err(Error::new(format!(
                "{}: replay buffer does not fit --buffer-size",
                what()
            )));
        }
        let rp = &mut agent.replay;
        rp.len = n as usize;
        rp.next = ck.header.replay_next;
        let d = FEAT_DIM as i64;
        let fill = |name: &str, shape: &[i64], dst: &mut Vec<f32>| -> Result<()> {
            let src = ck.data(name, shape).context(what())?;
            dst[..src.len()].copy_from_slice(src);
            Ok(())
        };
        fill("replay.obs", &[n, d], &mut rp.obs)?;
        fill("replay.act", &[n], &mut rp.act)?;
        fill("replay.rew", &[n], &mut rp.rew)?;
        fill("replay.next_obs", &[n, d], &mut rp.next_obs)?;
        fill("replay.done", &[n], &mut rp.done)?;
        if hyper.n_step > 1 {
            fill("replay.discount", &[n], &mut rp.discount)?;
        } else {
            rp.discount.fill(hyper.gamma as f32);
        }
        agent.rng = ck.header.rng.clone();
        agent.noise = ck.header.noise;
        agent.counters = ck.header.counters;
        agent.policy.sync(&agent.actor)?;
        Ok((agent, ck.header.extra))
    }
}

/// A tensor's numbers as `f32`s.
fn to_vec(t: &Tensor) -> Result<Vec<f32>> {
    let t = t.f_to_kind(Kind::Float)?.f_contiguous()?;
    let n = t.numel();
    let mut v = vec![0.0f32; n];
    t.f_copy_data(&mut v, n)?;
    Ok(v)
}

/// The JSON header of a checkpoint: everything that is not a tensor.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Header {
    hyper: Hyper,
    counters: Counters,
    rng: Rng,
    noise: OuNoise,
    actor_adam_t: i64,
    critic_adam_t: i64,
    /// Adam steps of the second critic (`--twin-critics` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    critic2_adam_t: Option<i64>,
    replay_next: usize,
    /// Name and shape of each tensor, in the order of the data that follows.
    tensors: Vec<(String, Vec<i64>)>,
    extra: serde_json::Value,
}

/// First bytes of every checkpoint file.
const MAGIC: &[u8] = b"shellflip-ddpg-checkpoint-v1\n";

/// A checkpoint file read and verified: `MAGIC`, header length (u64 LE), the
/// JSON header, the tensors' `f32` LE data, then the SHA-256 of everything before.
struct Checkpoint {
    header: Header,
    /// Each tensor's numbers, in the header's order.
    data: Vec<Vec<f32>>,
}

impl Checkpoint {
    fn write<'a>(
        path: &Path,
        header: &Header,
        data: impl Iterator<Item = &'a [f32]>,
    ) -> Result<()> {
        let head = serde_json::to_vec(header)?;
        let mut bytes = Vec::with_capacity(MAGIC.len() + 8 + head.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&(head.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&head);
        for d in data {
            bytes.reserve(4 * d.len());
            for x in d {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        let sum = Sha256::digest(&bytes);
        bytes.extend_from_slice(&sum);
        let tmp = path.with_extension("tmp");
        let write = || -> std::io::Result<()> {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(&bytes)?;
            f.sync_all()?;
            std::fs::rename(&tmp, path)
        };
        write()
            .inspect_err(|_| {
                let _ = std::fs::remove_file(&tmp);
            })
            .context(format!("writing checkpoint {}", path.display()))
    }

    fn read(path: &Path) -> Result<Checkpoint> {
        let what = || format!("checkpoint {}", path.display());
        let bytes = crate::files::read_limited(
            path,
            "checkpoint",
            crate::files::MAX_CHECKPOINT_BYTES,
            Some(MAGIC),
        )?;
        let corrupt = |why: &str| Error::new(format!("{}: corrupt ({why})", what()));
        if bytes.len() < MAGIC.len() + 8 + 32 || !bytes.starts_with(MAGIC) {
            return Err(corrupt("not a shellflip checkpoint"));
        }
        let (body, sum) = bytes.split_at(bytes.len() - 32);
        if Sha256::digest(body).as_slice() != sum {
            return Err(corrupt("checksum mismatch"));
        }
        let mut len = [0u8; 8];
        len.copy_from_slice(&body[MAGIC.len()..MAGIC.len() + 8]);
        let start = MAGIC.len() + 8;
        let end = usize::try_from(u64::from_le_bytes(len))
            .ok()
            .and_then(|l| start.checked_add(l))
            .filter(|&e| e <= body.len())
            .ok_or_else(|| corrupt("bad header length"))?;
        let header: Header =
            serde_json::from_slice(&body[start..end]).map_err(|_| corrupt("bad header"))?;
        let mut data = Vec::with_capacity(header.tensors.len());
        let mut at = end;
        for (_, shape) in &header.tensors {
            let n = shape
                .iter()
                .try_fold(1usize, |acc, &d| {
                    usize::try_from(d).ok().and_then(|d| acc.checked_mul(d))
                })
                .ok_or_else(|| corrupt("bad shape"))?;
            let stop = n
                .checked_mul(4)
                .and_then(|b| at.checked_add(b))
                .filter(|&s| s <= body.len());
            let stop = stop.ok_or_else(|| corrupt("truncated"))?;
            data.push(
                body[at..stop]
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            );
            at = stop;
        }
        if at != body.len() {
            return Err(corrupt("trailing bytes"));
        }
        Ok(Checkpoint { header, data })
    }

    /// Where the run's policy is: the best validated actor if there is one.
    fn policy_prefix(&self) -> &'static str {
        if self.index("best_actor.l0.weight").is_ok() {
            "best_actor"
        } else {
            "actor"
        }
    }

    fn index(&self, name: &str) -> Result<usize> {
        self.header
            .tensors
            .iter()
            .position(|(n, _)| n == name)
            .ok_or_else(|| Error::new(format!("has no tensor {name}")))
    }

    fn shape(&self, name: &str) -> Result<Vec<i64>> {
        Ok(self.header.tensors[self.index(name)?].1.clone())
    }

    /// The numbers of tensor `name`, which must have shape `shape`.
    fn data(&self, name: &str, shape: &[i64]) -> Result<&[f32]> {
        let i = self.index(name)?;
        let found = &self.header.tensors[i].1;
        if found != shape {
            return Err(Error::new(format!(
                "{name} has shape {found:?}, expected {shape:?} (a network of another shape?)"
            )));
        }
        Ok(&self.data[i])
    }

    fn tensor(&self, name: &str, shape: &[i64]) -> Result<Tensor> {
        Ok(Tensor::f_from_slice(self.data(name, shape)?)?.f_view(shape)?)
    }

    /// Network `prefix`, checked against the shapes `hidden` implies.
    fn net(&self, prefix: &str, role: Role, hidden: &[usize]) -> Result<Net> {
        let mut net = Net::new(role, hidden, &mut Rng::new(0));
        let mut params = Vec::with_capacity(net.num_params());
        for (name, shape, _) in &net.layout {
            params.extend_from_slice(self.data(&format!("{prefix}.{name}"), shape)?);
        }
        let mut stats = Vec::with_capacity(2 * FEAT_DIM);
        for name in STATS {
            stats.extend_from_slice(self.data(&format!("{prefix}.{name}"), &[FEAT_DIM as i64])?);
        }
        net.params = Tensor::f_from_slice(&params)?.set_requires_grad(true);
        net.stats = Tensor::f_from_slice(&stats)?;
        let expected = net.layout.len() + STATS.len();
        let found = self
            .header
            .tensors
            .iter()
            .filter(|(n, _)| n.strip_prefix(prefix).is_some_and(|r| r.starts_with('.')))
            .count();
        if found != expected {
            return Err(Error::new(format!(
                "{prefix} has {found} tensors, expected {expected} (a network of another depth?)"
            )));
        }
        Ok(net)
    }
}

/// The policy of the checkpoint at `path` (see [`Policy::load`]) as named
/// tensors plus `bn.eps`, for `export`.
pub fn actor_tensors(path: &Path) -> Result<Vec<(String, Tensor)>> {
    let ck = Checkpoint::read(path)?;
    let hyper = ck.header.hyper.clone();
    let actor = ck
        .net(ck.policy_prefix(), Role::Actor, &hyper.actor_hidden)
        .context(format!("checkpoint {}", path.display()))?;
    let mut out = actor.named();
    out.push(("bn.eps".into(), Tensor::from_slice(&[hyper.bn_eps as f32])));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// State k of the hand-made episodes: every feature k.
    fn state(k: usize) -> [f32; FEAT_DIM] {
        [k as f32; FEAT_DIM]
    }

    /// Plays rewards 1, 2, 4, … (step k from state k to k + 1, action k/10)
    /// into a fresh buffer with `n_step` and γ = 0.5 (exact in f32); the last
    /// of `steps` steps ends the episode with `end` (`None`: the step after
    /// it is unstable). Returns each stored transition as (first state's
    /// feature, action, return, last state's feature, done, discount, boot).
    fn play(
        n_step: u64,
        steps: usize,
        end: Option<End>,
    ) -> Vec<(f32, f32, f32, f32, f32, f32, f32)> {
        let h = Hyper {
            n_step,
            gamma: 0.5,
            ..Hyper::default()
        };
        let mut replay = Replay::new(16);
        let mut window = Window::new();
        for k in 0..steps {
            let last = k + 1 == steps;
            let step_end = match (last, end) {
                (true, Some(e)) => e,
                _ => End::Running,
            };
            let r = f64::from(1u32 << k);
            let step = (state(k), k as f32 / 10.0, r);
            record_step(
                &mut replay,
                &mut window,
                &h,
                Some(step),
                &state(k + 1),
                step_end,
            );
        }
        if end.is_none() {
            record_step(
                &mut replay,
                &mut window,
                &h,
                None,
                &state(steps),
                End::Truncated,
            );
        }
        assert!(window.is_empty(), "an episode's end leaves nothing pending");
        let mut batch = Minibatch::new(1);
        (0..replay.len())
            .map(|i| {
                // What the update sees of transition i: a one-row minibatch.
                let mut one = Replay::new(1);
                let mut s = [0.0; FEAT_DIM];
                s.copy_from_slice(&replay.obs[i * FEAT_DIM..(i + 1) * FEAT_DIM]);
                let mut s2 = [0.0; FEAT_DIM];
                s2.copy_from_slice(&replay.next_obs[i * FEAT_DIM..(i + 1) * FEAT_DIM]);
                let done = replay.done[i] == 1.0;
                one.push(
                    &s,
                    replay.act[i],
                    replay.rew[i],
                    &s2,
                    done,
                    replay.discount[i],
                );
                one.sample(&mut Rng::new(0), &mut batch);
                assert_eq!((batch.obs[0], batch.next_obs[0]), (s[0], s2[0]));
                let row = (s[0], replay.act[i], replay.rew[i], s2[0]);
                (
                    row.0,
                    row.1,
                    row.2,
                    row.3,
                    replay.done[i],
                    replay.discount[i],
                    batch.boot[0],
                )
            })
            .collect()
    }

    #[test]
    fn n_step_transitions_have_the_known_returns_discounts_and_ends() {
        // Five steps (rewards 1, 2, 4, 8, 16), N = 3, recovered on the last:
        // full windows first, then the shorter ones inside the episode's end,
        // which do not bootstrap (boot 0).
        let recovered = play(3, 5, Some(End::Terminated));
        let expected = vec![
            (
                0.0,
                0.0,
                1.0 + 0.5 * 2.0 + 0.25 * 4.0,
                3.0,
                0.0,
                0.125,
                0.125,
            ),
            (
                1.0,
                0.1,
                2.0 + 0.5 * 4.0 + 0.25 * 8.0,
                4.0,
                0.0,
                0.125,
                0.125,
            ),
            (
                2.0,
                0.2,
                4.0 + 0.5 * 8.0 + 0.25 * 16.0,
                5.0,
                1.0,
                0.125,
                0.0,
            ),
            (3.0, 0.3, 8.0 + 0.5 * 16.0, 5.0, 1.0, 0.25, 0.0),
            (4.0, 0.4, 16.0, 5.0, 1.0, 0.5, 0.0),
        ];
        assert_eq!(recovered, expected);
        // The same at the time limit: the short windows bootstrap from the
        // last state with γᵐ of their own length.
        let truncated = play(3, 5, Some(End::Truncated));
        let mut bootstrapped = expected.clone();
        for t in &mut bootstrapped[2..] {
            (t.4, t.6) = (0.0, t.5);
        }
        assert_eq!(truncated, bootstrapped);
        // An unstable step after two: neither is a full window; both
        // bootstrap from the last stable state, 2.
        assert_eq!(
            play(3, 2, None),
            vec![
                (0.0, 0.0, 1.0 + 0.5 * 2.0, 2.0, 0.0, 0.25, 0.25),
                (1.0, 0.1, 2.0, 2.0, 0.0, 0.5, 0.5),
            ]
        );
        // N = 1 is one-step DDPG: every step stored as it happens, with γ.
        assert_eq!(
            play(1, 3, Some(End::Terminated)),
            vec![
                (0.0, 0.0, 1.0, 1.0, 0.0, 0.5, 0.5),
                (1.0, 0.1, 2.0, 2.0, 0.0, 0.5, 0.5),
                (2.0, 0.2, 4.0, 3.0, 1.0, 0.5, 0.0),
            ]
        );
        // A window longer than the episode: every transition is a short one.
        assert_eq!(
            play(10, 2, Some(End::Truncated)),
            vec![
                (0.0, 0.0, 1.0 + 0.5 * 2.0, 2.0, 0.0, 0.25, 0.25),
                (1.0, 0.1, 2.0, 2.0, 0.0, 0.5, 0.5),
            ]
        );
    }
}
