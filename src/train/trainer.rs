//! The [`Trainer`]: one run's learner, environments, start states, log and
//! progress, and the three things a run does over and over — a training
//! [`episode`](Trainer::episode), a [`validation`](Trainer::validate) of the
//! current actor, a [`checkpoint`](Trainer::checkpoint).

use super::config::Config;
use super::progress::{Progress, Restart, Score, Validation};
use super::starts::{Start, StartSampler};
use crate::control::{Controller, Factory};
use crate::ddpg::{Agent, Ddpg, Policy};
use crate::env::Env;
use crate::error::Result;
use crate::eval::{Batch, EvalPlan};
use crate::log::{Live, RunInfo, TrainEpisode, TrainLog};
use crate::metrics::Table2;
use crate::rng::Rng;
use crate::robot::Robot;
use crate::rundir::RunDir;
use crate::sim::Model;
use std::time::Instant;

/// A training run in progress (see the module docs).
pub struct Trainer<'a> {
    run: &'a RunDir,
    config: &'a Config,
    agent: Agent,
    progress: Progress,
    /// The task's environment: plain and reference starts.
    env: Env<'a>,
    /// The wide-start environment (only the reset noise differs).
    env_wide: Env<'a>,
    starts: StartSampler,
    /// Every evaluation's batch: the task's environment, on all cores.
    batch: Batch<'a>,
    /// Batch seed of the validations (disjoint from training's and the final ones).
    validation_seed: u64,
    log: TrainLog,
    /// When this process took the run over.
    started: Instant,
}

impl<'a> Trainer<'a> {
    /// Takes over the run in `run` defined by `config` at the state of
    /// `agent` and `progress` (fresh, or from its checkpoint; `old_log`: the
    /// earlier train.mcap of a resumed run, whose records it copies).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        model: &'a Model,
        robot: &'a Robot,
        mjcf_text: &str,
        run: &'a RunDir,
        config: &'a Config,
        agent: Agent,
        mut progress: Progress,
        old_log: Option<&[u8]>,
        live: Option<&Live>,
    ) -> Result<Trainer<'a>> {
        progress.config = Some(config.clone());
        let mut env = Env::new(model, robot, config.env)?;
        let env_wide = Env::new(model, robot, config.env_wide)?;
        let batch = Batch {
            model,
            robot,
            cfg: config.env,
            threads: crate::eval::default_threads(),
            record_poses: false,
        };
        let validation_seed = Rng::derive(config.seed, 3).next_u64();
        let reference_seed = Rng::derive(config.seed, 4).next_u64();
        let starts = StartSampler::new(&config.schedule, &mut env, reference_seed)?;
        let log = open_log(run, live, model, mjcf_text, config, &progress, old_log)?;
        Ok(Trainer {
            run,
            config,
            agent,
            progress,
            env,
            env_wide,
            starts,
            batch,
            validation_seed,
            log,
            started: Instant::now(),
        })
    }

    /// The learner.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// Env steps trained so far (all attempts together).
    pub fn env_steps(&self) -> u64 {
        self.agent.counters.env_steps
    }

    /// The progress bar's message (see `Progress::status`).
    pub(super) fn status(&self) -> String {
        self.progress.status(self.agent.counters.episodes)
    }

    /// One training episode from a start the sampler draws, logged and kept
    /// in the run's history.
    pub fn episode(&mut self) -> Result<TrainEpisode> {
        let start = self.starts.sample(self.agent.rng());
        let env = match start {
            Start::Wide(_) => &mut self.env_wide,
            Start::Task(_) | Start::Reference { .. } => &mut self.env,
        };
        let t0 = Instant::now();
        let starts = &self.starts;
        let stats = self.agent.episode(env, |e| starts.reset(e, start))?;
        let finite = |x: f64| x.is_finite().then_some(x);
        let record = TrainEpisode {
            episode: self.agent.counters.episodes as usize - 1,
            env_steps: self.agent.counters.env_steps,
            ret: stats.ret,
            length: stats.length,
            recovered: stats.recovered,
            critic_loss: finite(stats.critic_loss),
            actor_loss: finite(stats.actor_loss),
            steps_per_s: stats.length as f64 / t0.elapsed().as_secs_f64().max(1e-9),
        };
        self.log.episode(&record)?;
        self.progress.history.push(record.clone());
        Ok(record)
    }

    /// Whether the episode that began at `before` env steps crossed a
    /// multiple of the schedule's `eval_every`: a validation is due.
    pub fn validation_due(&self, before: u64) -> bool {
        let every = self.config.schedule.eval_every;
        before / every != self.env_steps() / every
    }

    /// The current actor on the validation seeds: scored, kept as the run's
    /// policy if it beats the best so far, its rollouts logged (the first
    /// with its 3D poses).
    pub fn validate(&mut self) -> Result<Validation> {
        let policy = self.agent.policy().clone();
        let factory = move || Ok(Box::new(Ddpg::new(policy.clone())) as Box<dyn Controller>);
        let batch = Batch {
            record_poses: true,
            ..self.batch
        };
        let episodes = self.config.schedule.eval_episodes;
        let mut traces = batch.run(&factory, self.validation_seed, episodes, 0)?;
        let row = crate::metrics::table2("ddpg", &traces, None);
        let mean_return = traces
            .iter()
            .map(|t| t.samples.iter().map(|s| s.reward).sum::<f64>())
            .sum::<f64>()
            / traces.len().max(1) as f64;
        let score = Score {
            success_rate: row.success_rate,
            median_s: row.adjustment_time_s.map(|s| s.median),
            mean_return,
        };
        let p = &mut self.progress;
        if p.best.is_none_or(|best| score.beats(&best)) {
            p.best = Some(score);
            self.agent.keep_as_best();
        }
        p.last_eval = Some(row.success_rate);
        let validation = Validation {
            env_steps: self.agent.counters.env_steps,
            attempt: self.agent.counters.restarts,
            success_rate: score.success_rate,
            median_s: score.median_s,
            wall_s: p.wall_s + self.started.elapsed().as_secs_f64(),
        };
        p.validations.push(validation.clone());
        // The 3D topics draw the first rollout of each validation (all of
        // them would make train.mcap tens of MB larger; docs/foxglove.md).
        for t in traces.iter_mut().skip(1) {
            t.poses = Vec::new();
        }
        for t in &traces {
            self.log.rollout(t)?;
        }
        Ok(validation)
    }

    /// Whether the run is done by its schedule's stopping rule
    /// (`Schedule::stop_when_done`), checked after a validation; if so,
    /// records where it stopped. Once a run has stopped, the rule is off for
    /// the rest of it (a resumption trains on to its steps).
    pub fn done(&mut self) -> bool {
        let p = &mut self.progress;
        if p.done_at.is_some() || !p.is_done(self.config.schedule.stop_when_done) {
            return false;
        }
        p.done_at = Some(self.agent.counters.env_steps);
        true
    }

    /// Starts a new attempt if the current one should be given up after the
    /// episode that began at `before` env steps (see `Schedule::restart_after`).
    pub fn restart_if_stuck(&mut self, before: u64) -> Result<Option<Restart>> {
        let warmup = self.config.hyper.warmup_steps;
        let c = &self.agent.counters;
        let Some(why) = self
            .progress
            .should_restart(&self.config.schedule, warmup, c, before)
        else {
            return Ok(None);
        };
        self.agent.restart(self.config.seed)?;
        self.progress.last_eval = None;
        let restart = Restart {
            env_steps: self.agent.counters.env_steps,
            why,
            seed: crate::ddpg::restart_seed(self.config.seed, self.agent.counters.restarts),
        };
        self.progress.restarts.push(restart.clone());
        self.save()?;
        Ok(Some(restart))
    }

    /// Writes the checkpoint (the whole state, the log's position included)
    /// and `validation.json`.
    pub fn checkpoint(&mut self) -> Result<()> {
        self.progress.log_rollouts = Some((self.log.rollouts(), self.log.next_slot_ns()));
        self.save()
    }

    /// Writes the checkpoint and `validation.json` as the state stands.
    fn save(&self) -> Result<()> {
        let mut p = self.progress.clone();
        p.wall_s += self.started.elapsed().as_secs_f64();
        self.agent
            .save(&self.run.checkpoint(), &serde_json::to_value(&p)?)?;
        self.run.write(
            crate::rundir::VALIDATION,
            serde_json::to_string_pretty(&p.validation_file())?.as_bytes(),
        )
    }

    /// Checkpoints and completes train.mcap: the run stops here and resumes
    /// from here.
    pub fn stop(mut self) -> Result<()> {
        self.checkpoint()?;
        self.log.finish()
    }

    /// Ends the run: the final evaluation of its policy (the best validated
    /// actor) on the final seeds, written to `eval.json`, the last
    /// checkpoint, train.mcap completed.
    pub fn finish(mut self) -> Result<Table2> {
        let policy = self.agent.best_policy()?;
        let (row, _) = final_eval(&self.batch, &policy, self.config.final_episodes)?;
        self.run.write(
            crate::rundir::EVAL,
            serde_json::to_string_pretty(&row)?.as_bytes(),
        )?;
        self.checkpoint()?;
        self.log.finish()?;
        Ok(row)
    }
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
        log.episode(e)?;
    }
    Ok(log)
}

/// Batch seed of the final evaluation: the same seeds as `shellflip eval --seed 0`,
/// which training never resets from (its seeds come from the run's RNG).
pub const FINAL_SEED: u64 = 0;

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
