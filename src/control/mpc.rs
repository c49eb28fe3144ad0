//! The MPC oracle: predictive sampling (MuJoCo MPC, Howell et al. 2022) with
//! the exact simulator.
//!
//! At a re-plan, the full MuJoCo state of the running episode is copied
//! ([`Env::copy_state_from`]) into one look-ahead environment per thread; N
//! action sequences — the current plan and N − 1 Gaussian perturbations of its
//! knots — are rolled out over the horizon, and the cheapest under an
//! upright-and-still cost becomes the plan. The plan's action at the current
//! time is applied, and the plan is followed between re-plans (every k control
//! steps). It is an **oracle**: it reads the privileged full state and plans
//! with the exact model, which no real robot's controller has; it bounds what
//! feedback can do on this model, it is not a deployable baseline.

use super::Controller;
use crate::env::{leg_mount_angle, Env, EnvConfig, Observation};
use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::robot::Robot;
use crate::sim::Model;
use serde::Serialize;

/// The planner's sizes, as `eval --mpc-*` sets them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MpcConfig {
    /// Action sequences rolled out per re-plan (the current plan is one of them).
    pub samples: usize,
    /// Look-ahead (s).
    pub horizon_s: f64,
    /// Re-plan every this many control steps.
    pub replan_every: usize,
    /// Knots of the piecewise-linear action spline over the horizon (≥ 2).
    pub knots: usize,
    /// Standard deviation of the knot perturbations (action units).
    pub noise: f64,
    /// Threads the rollouts of one re-plan are split over; the plan does not depend on it.
    pub threads: usize,
    /// Seed of the perturbations; every episode restarts the same stream.
    pub seed: u64,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            samples: 16,
            horizon_s: 1.0,
            replan_every: 5,
            knots: 5,
            noise: 0.5,
            threads: 1,
            seed: 0,
        }
    }
}

impl MpcConfig {
    /// Checks the sizes: [`ErrorKind::Invalid`] naming the refused field
    /// (the command line names its flag).
    ///
    /// [`ErrorKind::Invalid`]: crate::error::ErrorKind::Invalid
    pub fn validate(&self) -> Result<()> {
        if self.samples < 2 {
            return Err(Error::invalid(&["samples"], "`samples` must be at least 2"));
        }
        if !(self.horizon_s.is_finite() && self.horizon_s > 0.0) {
            return Err(Error::invalid(
                &["horizon_s"],
                "`horizon_s` must be a positive number of seconds",
            ));
        }
        if self.replan_every == 0 {
            return Err(Error::invalid(
                &["replan_every"],
                "`replan_every` must be at least 1",
            ));
        }
        if self.knots < 2 {
            return Err(Error::invalid(&["knots"], "`knots` must be at least 2"));
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(Error::invalid(
                &["noise"],
                "`noise` must be a finite number ≥ 0",
            ));
        }
        if self.threads == 0 {
            return Err(Error::invalid(&["threads"], "`threads` must be at least 1"));
        }
        Ok(())
    }
}

/// Stage cost of one control step (per second): the legs' mounting angle from
/// world down squared (π² lying inverted, 0 upright) and, once within 1 rad of
/// upright, the roll rate and the hip angle (still, on straight legs).
/// Recovering ends a rollout: the steps after it cost nothing.
pub fn stage_cost(obs: &Observation) -> f64 {
    let e = leg_mount_angle(obs.phi);
    let near = if e < 1.0 {
        0.2 * obs.phi_dot * obs.phi_dot + 2.0 * obs.theta * obs.theta
    } else {
        0.0
    };
    e * e + near
}

/// A piecewise-linear action sequence: `values[j]` at `t0 + j·spacing`, held after the last knot.
#[derive(Debug, Clone, PartialEq)]
struct Spline {
    t0: f64,
    spacing: f64,
    values: Vec<f64>,
}

impl Spline {
    fn at(&self, t: f64) -> f64 {
        let s = ((t - self.t0) / self.spacing).max(0.0);
        let j = s.floor() as usize;
        if j + 1 >= self.values.len() {
            return *self.values.last().expect("a spline has knots");
        }
        let f = s - j as f64;
        self.values[j] * (1.0 - f) + self.values[j + 1] * f
    }

    /// The same sequence re-knotted from `t0` on.
    fn shifted(&self, t0: f64) -> Spline {
        Spline {
            t0,
            spacing: self.spacing,
            values: (0..self.values.len())
                .map(|j| self.at(t0 + j as f64 * self.spacing))
                .collect(),
        }
    }
}

/// The predictive-sampling controller (see the module docs: an oracle).
pub struct Mpc<'m> {
    cfg: MpcConfig,
    /// One pair of look-ahead environments per thread.
    workers: Vec<Worker<'m>>,
    plan: Spline,
    rng: Rng,
    steps: usize,
    t: f64,
}

/// A rollout thread's environments (no push, no time limit): the episode's
/// state at the re-plan, and the one each candidate is rolled out on.
struct Worker<'m> {
    start: Env<'m>,
    scratch: Env<'m>,
}

impl<'m> Mpc<'m> {
    /// A planner for `model` with the episode configuration `env_cfg` (its control rate and
    /// recovered criterion; the look-ahead drops its push and time limit).
    pub fn new(
        cfg: MpcConfig,
        model: &'m Model,
        robot: &'m Robot,
        env_cfg: EnvConfig,
    ) -> Result<Mpc<'m>> {
        cfg.validate()?;
        let look = EnvConfig {
            push: None,
            time_limit_s: f64::INFINITY,
            ..env_cfg
        };
        let workers = (0..cfg.threads)
            .map(|_| {
                Ok(Worker {
                    start: Env::new(model, robot, look)?,
                    scratch: Env::new(model, robot, look)?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Mpc {
            plan: Spline {
                t0: 0.0,
                spacing: cfg.horizon_s / (cfg.knots - 1) as f64,
                values: vec![0.0; cfg.knots],
            },
            rng: Rng::new(cfg.seed),
            cfg,
            workers,
            steps: 0,
            t: 0.0,
        })
    }

    /// Cost of following `plan` from `env`'s state for the horizon (∞ if physics goes unstable).
    fn rollout(env: &mut Env<'_>, plan: &Spline, horizon_s: f64) -> f64 {
        let dt = env.dt();
        let steps = (horizon_s / dt).round().max(1.0) as usize;
        let t0 = env.data().time();
        let mut cost = 0.0;
        for i in 0..steps {
            let a = plan.at(t0 + i as f64 * dt);
            match env.step(a) {
                Ok(s) if s.info.unstable => return f64::INFINITY,
                Ok(s) => {
                    cost += stage_cost(&s.obs) * dt;
                    if s.terminated {
                        break;
                    }
                }
                Err(_) => return f64::INFINITY,
            }
        }
        cost
    }

    /// One predictive-sampling update from the state of `env`.
    fn replan(&mut self, env: &Env<'_>) {
        let now = env.data().time();
        let nominal = self.plan.shifted(now);
        let mut candidates = vec![nominal.clone()];
        for _ in 1..self.cfg.samples {
            let mut c = nominal.clone();
            for v in &mut c.values {
                *v = (*v + self.cfg.noise * self.rng.normal()).clamp(-1.0, 1.0);
            }
            candidates.push(c);
        }
        // A candidate whose state MuJoCo could not copy keeps an infinite cost.
        let copied: Vec<bool> = self
            .workers
            .iter_mut()
            .map(|w| w.start.copy_state_from(env).is_ok())
            .collect();
        let horizon = self.cfg.horizon_s;
        let threads = self.workers.len();
        let (candidates, copied) = (&candidates, &copied);
        // Worker k rolls out candidates k, k + threads, ... from its copy of the state.
        let work = move |k: usize, w: &mut Worker<'m>| -> Vec<(usize, f64)> {
            (k..candidates.len())
                .step_by(threads)
                .filter(|_| copied[k])
                .map(|i| match w.scratch.copy_state_from(&w.start) {
                    Ok(()) => (i, Self::rollout(&mut w.scratch, &candidates[i], horizon)),
                    Err(_) => (i, f64::INFINITY),
                })
                .collect()
        };
        let results: Vec<Vec<(usize, f64)>> = if threads == 1 {
            vec![work(0, &mut self.workers[0])]
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = self
                    .workers
                    .iter_mut()
                    .enumerate()
                    .map(|(k, w)| scope.spawn(move || work(k, w)))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("an MPC rollout thread panicked"))
                    .collect()
            })
        };
        let mut costs = vec![f64::INFINITY; candidates.len()];
        for (i, c) in results.into_iter().flatten() {
            costs[i] = c;
        }
        // Lowest cost; ties go to the lower index (the current plan first).
        let best = (0..costs.len())
            .min_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)))
            .expect("at least two samples");
        self.plan = candidates[best].clone();
    }
}

impl Controller for Mpc<'_> {
    fn name(&self) -> &'static str {
        "mpc"
    }

    fn reset(&mut self) {
        self.plan.t0 = 0.0;
        self.plan.values.iter_mut().for_each(|v| *v = 0.0);
        self.rng = Rng::new(self.cfg.seed);
        self.steps = 0;
        self.t = 0.0;
    }

    /// Without the simulator state the plan is followed open loop.
    fn act(&mut self, _obs: &Observation, dt: f64) -> f64 {
        let a = self.plan.at(self.t);
        self.t += dt;
        a
    }

    fn act_in(&mut self, env: &Env<'_>, _obs: &Observation, dt: f64) -> f64 {
        if self.steps.is_multiple_of(self.cfg.replan_every) {
            self.replan(env);
        }
        self.steps += 1;
        self.t = env.data().time();
        let a = self.plan.at(self.t);
        self.t += dt;
        a
    }
}
