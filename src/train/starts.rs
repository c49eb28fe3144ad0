//! Where training episodes start: the task's own reset, a wide random roll
//! (exploring starts) or a state of a scripted recovery (reference state
//! initialization, Peng et al. 2018), drawn by the [`StartSampler`].

use super::config::Schedule;
use crate::control::swing::{Swing, SwingGains};
use crate::control::tuning::Tuning;
use crate::control::Controller;
use crate::env::{Env, Observation, Snapshot, Start as EnvStart};
use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::rollout::run_episode;

/// The start of one training episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// The task's reset from this seed.
    Task(u64),
    /// The wide-start environment's reset from this seed.
    Wide(u64),
    /// Reference state number `state` of the sampler, with the task's body,
    /// ground and sensing drawn from `seed` (on the randomized task; on the
    /// terrain task from the seed the state was recorded on, whose ground
    /// the pose lies on).
    Reference { state: usize, seed: u64 },
}

/// A state of a scripted recovery and the seed of the episode it was recorded in.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub snapshot: Snapshot,
    pub seed: u64,
}

/// Draws the start of each training episode from the run's RNG, in the
/// proportions of the [`Schedule`].
#[derive(Debug, Clone)]
pub struct StartSampler {
    wide_fraction: f64,
    reference_fraction: f64,
    references: Vec<Reference>,
    /// Replay a reference state in the world it was recorded in (the
    /// terrain task: a pose belongs to its ground), not in the drawn one.
    own_world: bool,
}

impl StartSampler {
    /// The sampler of `schedule`; its reference states are those of
    /// [`reference_states`] on `env` from `seed` (none without reference starts).
    pub fn new(schedule: &Schedule, env: &mut Env<'_>, seed: u64) -> Result<StartSampler> {
        let references = if schedule.reference_start_fraction > 0.0 {
            reference_states(env, seed, schedule.reference_episodes)?
        } else {
            Vec::new()
        };
        Ok(StartSampler {
            wide_fraction: schedule.wide_start_fraction,
            reference_fraction: schedule.reference_start_fraction,
            references,
            own_world: env.config().terrain.is_some(),
        })
    }

    /// The next start: a reset seed, then a uniform number that picks the
    /// kind (the seed also picks the reference state).
    pub fn sample(&self, rng: &mut Rng) -> Start {
        let seed = rng.next_u64();
        let u = rng.uniform();
        if u < self.wide_fraction {
            Start::Wide(seed)
        } else if u < self.wide_fraction + self.reference_fraction {
            Start::Reference {
                state: (seed % self.references.len() as u64) as usize,
                seed,
            }
        } else {
            Start::Task(seed)
        }
    }

    /// Resets `env` (the task's, or for [`Start::Wide`] the wide-start one) to `start`.
    pub fn reset(&self, env: &mut Env<'_>, start: Start) -> Result<Observation> {
        Ok(match start {
            Start::Task(seed) | Start::Wide(seed) => env.reset(EnvStart::Seed(seed))?,
            Start::Reference { state, seed } => {
                let r = &self.references[state];
                env.reset(EnvStart::Snapshot {
                    snapshot: &r.snapshot,
                    world: Some(if self.own_world { r.seed } else { seed }),
                })?
            }
        })
    }
}

/// Start states for reference state initialization: every control step of
/// `episodes` recoveries by the scripted swing, from the task's own resets
/// (seeds drawn from `seed`), up to the start of the recovered hold. Only
/// the states are used; the learner never sees the swing's actions. The
/// episodes run through evaluation's loop ([`crate::rollout::run_episode`]).
pub fn reference_states(env: &mut Env<'_>, seed: u64, episodes: usize) -> Result<Vec<Reference>> {
    let mut swing = Swing::new(SwingGains::tuned(&Tuning::measure(
        env.model(),
        env.robot(),
    )?));
    let mut recorder = Snapshots {
        ctrl: &mut swing,
        states: Vec::new(),
    };
    let mut states = Vec::new();
    for i in 0..episodes {
        let episode_seed = crate::eval::episode_seed(seed, i);
        let trace = run_episode(env, &mut recorder, i, episode_seed)?;
        if let Some(since) = trace.recovered_since() {
            recorder
                .states
                .truncate((since / env.dt()).round() as usize);
            states.extend(recorder.states.drain(..).map(|snapshot| Reference {
                snapshot,
                seed: episode_seed,
            }));
        }
    }
    if states.is_empty() {
        return Err(Error::new(
            "the scripted swing recovered in none of the reference episodes",
        ));
    }
    Ok(states)
}

/// `ctrl`, keeping the simulator's state before each of its actions.
struct Snapshots<'c> {
    ctrl: &'c mut dyn Controller,
    states: Vec<Snapshot>,
}

impl Controller for Snapshots<'_> {
    fn name(&self) -> &'static str {
        self.ctrl.name()
    }
    fn reset(&mut self) {
        self.ctrl.reset();
        self.states.clear();
    }
    fn act(&mut self, obs: &Observation, dt: f64) -> f64 {
        self.ctrl.act(obs, dt)
    }
    fn act_in(&mut self, env: &Env<'_>, obs: &Observation, dt: f64) -> f64 {
        self.states.push(env.snapshot());
        self.ctrl.act_in(env, obs, dt)
    }
}
