//! The learner: one training episode (Algorithm 1) and one update (critic
//! loss → actor loss → soft target update).

use super::adam::Adam;
use super::backprop::{mean_square_backward, neg_mean_backward, penalty_backward};
use super::features::{features, joint_features};
use super::hyper::Hyper;
use super::layout::Dims;
use super::net::{Net, Role};
use super::noise::{processes, OuNoise};
use super::policy::Policy;
use super::replay::{record_step, End, Minibatch, Replay, Window};
use super::tensors::Tensors;
use crate::env::{ActionMode, Env, Observation};
use crate::error::{Error, ErrorKind, Result};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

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
    /// Restarts made so far (see `train::Schedule::restart_after`).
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
    /// The networks' sizes (the action mode's).
    pub dims: Dims,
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

/// Everything of an [`Agent`]'s training state that is not a tensor (a
/// checkpoint's header keeps it; the field names are the file format's).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Scalars {
    pub hyper: Hyper,
    pub counters: Counters,
    rng: Rng,
    noise: OuNoise,
    actor_adam_t: i64,
    critic_adam_t: i64,
    /// Adam steps of the second critic (`Hyper::twin_critics` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    critic2_adam_t: Option<i64>,
    replay_next: usize,
    /// The networks' sizes; left out in the 1-D mode, so a checkpoint
    /// written before the joints mode loads as 1-D.
    #[serde(default, skip_serializing_if = "Dims::is_swing")]
    pub dims: Dims,
}

/// The name the run's policy has among an agent's saved tensors: the best
/// validated actor's if the run kept one, else the current actor's.
pub fn policy_prefix(src: &Tensors) -> &'static str {
    if src.has("best_actor.l0.weight") {
        "best_actor"
    } else {
        "actor"
    }
}

impl Agent {
    /// A fresh agent whose networks have sizes `dims`; all randomness
    /// (initial weights, noise, minibatches, exploring starts) comes from `seed`.
    pub fn new(hyper: Hyper, dims: Dims, seed: u64) -> Result<Agent> {
        hyper.validate()?;
        let mut init = Rng::derive(seed, 1);
        let actor = Net::new(Role::Actor, dims, &hyper.actor_hidden, &mut init);
        let critic = Net::new(Role::Critic, dims, &hyper.critic_hidden, &mut init);
        let critic2 = hyper.twin_critics.then(|| {
            let net = Net::new(Role::Critic, dims, &hyper.critic_hidden, &mut init);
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
            replay: Replay::new(hyper.buffer_size, dims),
            rng: Rng::derive(seed, 2),
            noise: OuNoise::new(processes(dims.actions)),
            batch: Minibatch::new(hyper.batch_size, dims),
            policy,
            dims,
            actor,
            critic,
            hyper,
            best: None,
            counters: Counters::default(),
        })
    }

    /// A warm-started agent (fine-tuning, `train --init-from`): [`Agent::new`]
    /// with the networks of another run's saved tensors `src` in place of the
    /// drawn ones. The actor and the target actor are both network
    /// `actor_prefix` of `src` (the source's policy), the critics and their
    /// targets are its own; the optimizers' moments start at zero, the replay
    /// empty and the counters at 0, so the run warms up as any other. The
    /// caller has checked that `src` holds networks of `dims` and `hyper`'s widths.
    pub fn warm_start(
        hyper: Hyper,
        dims: Dims,
        seed: u64,
        src: &Tensors,
        actor_prefix: &str,
    ) -> Result<Agent> {
        let mut agent = Agent::new(hyper, dims, seed)?;
        let h = &agent.hyper;
        let net = |prefix: &str, role: Role| {
            let hidden = match role {
                Role::Actor => &h.actor_hidden,
                Role::Critic => &h.critic_hidden,
            };
            Net::load_from(src, prefix, role, dims, hidden)
        };
        let actor = net(actor_prefix, Role::Actor)?;
        let critic = net("critic", Role::Critic)?;
        agent.target_actor = actor.detached_copy();
        agent.target_critic = net("target_critic", Role::Critic)?.detached_copy();
        if let Some(c2) = &mut agent.critic2 {
            c2.net = net("critic2", Role::Critic)?;
            c2.target = net("target_critic2", Role::Critic)?.detached_copy();
        }
        agent.policy = Policy::from_actor(&actor, h.bn_eps)?;
        agent.actor = actor;
        agent.critic = critic;
        Ok(agent)
    }

    /// Starts the run afresh (see `train::Schedule::restart_after`): a new agent from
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
            self.dims,
            restart_seed(run_seed, counters.restarts),
        )?;
        self.counters = counters;
        self.best = best;
        Ok(())
    }

    /// Adds every tensor of the training state to `out` (networks, then
    /// optimizers' moments, then the replay buffer) and returns the rest.
    pub fn save_into(&self, out: &mut Tensors) -> Result<Scalars> {
        self.actor.save_into("actor", out)?;
        self.critic.save_into("critic", out)?;
        self.target_actor.save_into("target_actor", out)?;
        self.target_critic.save_into("target_critic", out)?;
        if let Some(c2) = &self.critic2 {
            c2.net.save_into("critic2", out)?;
            c2.target.save_into("target_critic2", out)?;
        }
        if let Some(best) = &self.best {
            best.save_into("best_actor", out)?;
        }
        let actor_adam_t = self.actor_opt.save_into("actor_adam", out)?;
        let critic_adam_t = self.critic_opt.save_into("critic_adam", out)?;
        let critic2_adam_t = match &self.critic2 {
            Some(c2) => Some(c2.opt.save_into("critic2_adam", out)?),
            None => None,
        };
        let replay_next = self.replay.save_into(&self.hyper, out);
        Ok(Scalars {
            hyper: self.hyper.clone(),
            counters: self.counters,
            rng: self.rng.clone(),
            noise: self.noise.clone(),
            actor_adam_t,
            critic_adam_t,
            critic2_adam_t,
            replay_next,
            dims: self.dims,
        })
    }

    /// The agent [`Agent::save_into`] saved as `src` and `state`. Every
    /// network and optimizer comes from the saved numbers; nothing is drawn at
    /// random first.
    pub fn load_from(src: &Tensors, state: Scalars) -> Result<Agent> {
        let (hyper, dims) = (state.hyper, state.dims);
        if state.noise.actions() != processes(dims.actions) {
            return Err(Error::of_kind(
                ErrorKind::CorruptCheckpoint,
                "corrupt (exploration noise of another action size)",
            ));
        }
        let net = |prefix: &str, role: Role| {
            let hidden = match role {
                Role::Actor => &hyper.actor_hidden,
                Role::Critic => &hyper.critic_hidden,
            };
            Net::load_from(src, prefix, role, dims, hidden)
        };
        let actor = net("actor", Role::Actor)?;
        let critic = net("critic", Role::Critic)?;
        let critic2 = if hyper.twin_critics {
            let c2 = net("critic2", Role::Critic)?;
            let t = state.critic2_adam_t.ok_or_else(|| {
                Error::of_kind(
                    ErrorKind::CorruptCheckpoint,
                    "corrupt (no Adam step count of critic2)",
                )
            })?;
            Some(SecondCritic {
                target: net("target_critic2", Role::Critic)?.detached_copy(),
                opt: Adam::load_from(src, "critic2_adam", &c2, hyper.critic_lr, t)?,
                net: c2,
            })
        } else {
            None
        };
        let best = if src.has("best_actor.l0.weight") {
            Some(net("best_actor", Role::Actor)?.detached_copy())
        } else {
            None
        };
        let (actor_t, critic_t) = (state.actor_adam_t, state.critic_adam_t);
        Ok(Agent {
            target_actor: net("target_actor", Role::Actor)?.detached_copy(),
            target_critic: net("target_critic", Role::Critic)?.detached_copy(),
            actor_opt: Adam::load_from(src, "actor_adam", &actor, hyper.actor_lr, actor_t)?,
            critic_opt: Adam::load_from(src, "critic_adam", &critic, hyper.critic_lr, critic_t)?,
            critic2,
            replay: Replay::load_from(src, &hyper, dims, state.replay_next)?,
            rng: state.rng,
            noise: state.noise,
            policy: Policy::from_actor(&actor, hyper.bn_eps)?,
            batch: Minibatch::new(hyper.batch_size, dims),
            dims,
            best,
            counters: state.counters,
            actor,
            critic,
            hyper,
        })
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
    /// steps once the warm-up is over. `reset` starts the episode. `env`'s
    /// action mode must be the one the agent's sizes are of.
    pub fn episode(
        &mut self,
        env: &mut Env<'_>,
        reset: impl FnOnce(&mut Env<'_>) -> Result<Observation>,
    ) -> Result<EpisodeStats> {
        let h = self.hyper.clone();
        let mode = env.action_mode();
        if Dims::of(mode) != self.dims {
            return Err(Error::new(format!(
                "an agent of {} features and {} actions cannot act in the {} action mode",
                self.dims.features,
                self.dims.actions,
                mode.name()
            )));
        }
        let see = |env: &Env<'_>, obs: &Observation| -> Vec<f32> {
            match mode {
                ActionMode::Swing => features(obs).to_vec(),
                ActionMode::Joints => joint_features(obs, &env.proprio()).to_vec(),
            }
        };
        let dt = env.dt();
        let mut stats = EpisodeStats::default();
        let (mut closs, mut aloss, mut n_upd, mut n_act) = (0.0, 0.0, 0usize, 0usize);
        let mut window = Window::with_capacity(h.n_step as usize);
        let mut obs = reset(env)?;
        let mut s = see(env, &obs);
        let mut raw = vec![0.0; processes(self.dims.actions)];
        let mut noise = vec![0.0; self.dims.actions];
        let mut a = vec![0.0; self.dims.actions];
        self.noise.reset();
        loop {
            let warm = self.counters.env_steps - self.counters.attempt_start < h.warmup_steps;
            let std = if warm {
                h.warmup_noise_std
            } else {
                h.noise_std
            };
            let scale = h.noise_scale(std, obs.phi);
            self.noise
                .sample_into(&mut self.rng, 1.0, h.noise_tau_s, dt, scale, &mut raw);
            match mode {
                ActionMode::Swing => noise.copy_from_slice(&raw),
                ActionMode::Joints => h.joint_noise(&raw, &mut noise),
            }
            if warm {
                a.copy_from_slice(&noise);
            } else {
                self.policy.act_into(&s, &mut a);
                for (x, n) in a.iter_mut().zip(&noise) {
                    *x += n;
                }
            }
            for x in &mut a {
                *x = x.clamp(-1.0, 1.0);
            }
            let step = match mode {
                ActionMode::Swing => env.step(a[0])?,
                ActionMode::Joints => env.step_joints(&a)?,
            };
            self.counters.env_steps += 1;
            stats.length += 1;
            if step.info.unstable {
                // Unstable physics is not data: this step is not stored, and
                // the steps before it bootstrap from the last stable state.
                record_step(&mut self.replay, &mut window, &h, None, &s, End::Truncated);
                stats.unstable = true;
                break;
            }
            let s2 = see(env, &step.obs);
            let end = if step.terminated {
                End::Terminated
            } else if step.truncated {
                End::Truncated
            } else {
                End::Running
            };
            let this = (s, a.iter().map(|&x| x as f32).collect(), step.reward);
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
        let (f, na) = (self.dims.features as i64, self.dims.actions as i64);
        let s = Tensor::f_from_slice(&b.rows.obs)?.view([n, f]);
        let a = Tensor::f_from_slice(&b.rows.act)?.view([n, na]);
        let r = Tensor::f_from_slice(&b.rows.rew)?.view([n, 1]);
        let s2 = Tensor::f_from_slice(&b.rows.next_obs)?.view([n, f]);
        let boot = Tensor::f_from_slice(&b.boot)?.view([n, 1]);

        // 1. Critic(s): regress Q(s, a) on the n-step target
        //    y = R + γᵐ·(1 − done)·Q′(s′, a′), a′ = μ′(s′) (+ clipped noise),
        //    Q′ the smaller of the two target critics with `--twin-critics`.
        let y = tch::no_grad(|| -> Result<Tensor> {
            let mut a2 = self.target_actor.forward(&s2, None, false, h);
            if h.target_noise > 0.0 {
                let eps = Tensor::f_from_slice(&b.target_noise)?.view([n, na]);
                a2 = (a2 + eps).clamp(-1.0, 1.0);
            }
            let mut q2 = self.target_critic.forward(&s2, Some(&a2), false, h);
            if let Some(c2) = &self.critic2 {
                q2 = q2.minimum(&c2.target.forward(&s2, Some(&a2), false, h));
            }
            Ok(&r + boot * q2)
        })?;
        // Back through each critic by hand (`backprop`: autograd's own
        // formulas, bit for bit), from d mean((Q − y)²) / dQ.
        let regress = |q: &Net| -> Result<(Tensor, Tensor)> {
            let tape = q.taped(&s, Some(&a), true, h);
            let d = tch::no_grad(|| &tape.out - &y);
            let loss = tch::no_grad(|| d.square().mean(Kind::Float));
            Ok((loss, q.param_gradients(&tape, mean_square_backward(&d))?))
        };
        let (mut critic_loss, grads) = regress(&self.critic)?;
        let second = match &self.critic2 {
            Some(c2) => {
                let (loss, g) = regress(&c2.net)?;
                critic_loss = tch::no_grad(|| &critic_loss + loss);
                Some(g)
            }
            None => None,
        };
        self.critic_opt.step(&self.critic, &grads);
        if let (Some(c2), Some(g)) = (&mut self.critic2, second) {
            c2.opt.step(&c2.net, &g);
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
        let tape = self.actor.taped(&s, None, true, h);
        let act = tch::no_grad(|| tape.out.tanh());
        let critic = self.critic.taped(&s, Some(&act), false, h);
        let da = self
            .critic
            .action_gradient(&critic, neg_mean_backward(&critic.out));
        let mut grad_pre = Tensor::tanh_backward(&da, &act);
        let mut actor_loss = tch::no_grad(|| -critic.out.mean(Kind::Float));
        // Off (0), the penalty would add exact zeros to the loss and its gradient.
        if h.pre_tanh_penalty != 0.0 {
            grad_pre += penalty_backward(&tape.out, h.pre_tanh_penalty);
            actor_loss = tch::no_grad(|| {
                actor_loss + tape.out.square().mean(Kind::Float) * h.pre_tanh_penalty
            });
        }
        let grads = self.actor.param_gradients(&tape, grad_pre)?;
        self.actor_opt.step(&self.actor, &grads);

        // 3. Targets trail the online networks (with the actor's cadence).
        self.target_actor.soft_update(&self.actor, h.tau);
        self.target_critic.soft_update(&self.critic, h.tau);
        if let Some(c2) = &mut self.critic2 {
            c2.target.soft_update(&c2.net, h.tau);
        }
        Ok((critic_loss, Some(actor_loss.f_double_value(&[])?)))
    }
}
