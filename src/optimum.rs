//! The offline time-optimal open-loop search for the nominal start
//! (`shellflip optimum`) — with the MPC oracle, the floor estimate of this model.
//!
//! The search space is a bang-bang action sequence: segments of full action
//! with alternating signs (their durations are the parameters), then a linear
//! ramp from the last segment's sign to straight legs (its duration is one more
//! parameter), then zero. That is exactly the form of the scripted `bangbang`
//! law's actions on the nominal start, which is the search's warm start: its
//! replay is the first mean, so the search can only improve on it. The cost of
//! a sequence is its adjustment time (start of the recovered hold window) on
//! the nominal start (`inverted`, no perturbation); a sequence that has not
//! recovered by the cap costs the cap plus how far |φ| stayed from upright.
//! The optimizer is the cross-entropy method (Rubinstein 1999): sample a
//! population around a Gaussian, refit it to the best fifth, repeat.

use crate::control::swing::{Swing, SwingGains};
use crate::control::tuning::Tuning;
use crate::control::Controller;
use crate::env::{Env, EnvConfig, Start};
use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::robot::Robot;
use crate::sim::Model;
use std::f64::consts::PI;

/// A bang-bang open-loop action sequence (see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BangBang {
    /// Sign of the first segment.
    pub first_sign: f64,
    /// Duration of each full-action segment, signs alternating (s).
    pub segments_s: Vec<f64>,
    /// Duration of the ramp from the last segment's sign to 0 (s).
    pub ramp_s: f64,
}

impl BangBang {
    /// The action of control step `i` (of `dt` s each): every duration is
    /// rounded to whole control steps, the ramp falls linearly to 0 over its steps.
    pub fn at_step(&self, i: usize, dt: f64) -> f64 {
        let steps = |d: f64| (d / dt).round() as usize;
        let mut start = 0;
        let mut sign = self.first_sign;
        for (k, &d) in self.segments_s.iter().enumerate() {
            if k > 0 {
                sign = -sign;
            }
            if i < start + steps(d) {
                return sign;
            }
            start += steps(d);
        }
        let ramp = steps(self.ramp_s);
        if i < start + ramp {
            sign * (1.0 - (i - start) as f64 / ramp as f64)
        } else {
            0.0
        }
    }

    /// The parameters as one vector (segment durations, then the ramp).
    fn to_vec(&self) -> Vec<f64> {
        let mut v = self.segments_s.clone();
        v.push(self.ramp_s);
        v
    }

    fn from_vec(first_sign: f64, v: &[f64]) -> BangBang {
        let (ramp, segments) = v.split_last().expect("at least a ramp");
        BangBang {
            first_sign,
            segments_s: segments.iter().map(|d| d.max(0.0)).collect(),
            ramp_s: ramp.max(0.0),
        }
    }

    /// Reads the form off a recorded action sequence sampled every `dt` s:
    /// runs of ±1, then the ramp down to 0 (everything after the last full
    /// action). `None` if the sequence does not start with full action.
    pub fn fit(actions: &[f64], dt: f64) -> Option<BangBang> {
        let full = |a: f64| (a.abs() - 1.0).abs() < 1e-9;
        let first = *actions.first()?;
        if !full(first) {
            return None;
        }
        let mut segments = vec![0.0];
        let mut sign = first.signum();
        let mut i = 0;
        while i < actions.len() && full(actions[i]) {
            if actions[i].signum() != sign {
                sign = -sign;
                segments.push(0.0);
            }
            *segments.last_mut().expect("one segment") += dt;
            i += 1;
        }
        // The ramp starts from the last full action.
        let ramp = actions[i..]
            .iter()
            .position(|a| a.abs() < 1e-9)
            .map_or(actions.len() - i, |n| n + 1) as f64
            * dt;
        *segments.last_mut().expect("one segment") -= dt;
        Some(BangBang {
            first_sign: first.signum(),
            segments_s: segments,
            ramp_s: ramp,
        })
    }
}

/// The nominal start's scripted `bangbang` recovery: its action sequence in
/// bang-bang form, and its adjustment time (s).
pub fn scripted(model: &Model, robot: &Robot) -> Result<(BangBang, f64)> {
    let mut env = Env::new(model, robot, EnvConfig::default())?;
    let mut ctrl = Swing::named(
        "bangbang",
        SwingGains::bangbang(&Tuning::measure(model, robot)?),
    );
    ctrl.reset();
    let mut obs = env.reset(Start::Pose {
        roll: 0.0,
        roll_rate: 0.0,
        legs: [0.0; 4],
    })?;
    let mut actions = Vec::new();
    loop {
        let a = ctrl.act(&obs, env.dt());
        actions.push(a);
        let step = env.step(a)?;
        obs = step.obs;
        if step.terminated {
            let since = step.info.recovered_since.expect("terminated recovered");
            let plan = BangBang::fit(&actions, env.dt()).ok_or_else(|| {
                Error::new("the scripted law's actions do not start with full action")
            })?;
            return Ok((plan, since));
        }
        if step.truncated {
            return Err(Error::new(
                "the scripted bangbang law did not recover from the nominal start",
            ));
        }
    }
}

/// Adjustment time of `plan` on the nominal start (s), or — not recovered by
/// `cap_s` — the cap plus the closest |φ| came to upright, in rad, short of π.
pub fn evaluate(env: &mut Env<'_>, plan: &BangBang, cap_s: f64) -> Result<f64> {
    env.reset(Start::Pose {
        roll: 0.0,
        roll_rate: 0.0,
        legs: [0.0; 4],
    })?;
    let dt = env.dt();
    let mut best_phi: f64 = 0.0;
    for i in 0.. {
        let step = env.step(plan.at_step(i, dt))?;
        let t = step.info.t;
        if step.info.unstable {
            return Ok(cap_s + PI);
        }
        best_phi = best_phi.max(step.obs.phi.abs());
        if step.terminated {
            return Ok(step.info.recovered_since.unwrap_or(t));
        }
        if step.truncated || t > cap_s + dt / 2.0 {
            break;
        }
    }
    Ok(cap_s + (PI - best_phi).max(0.0))
}

/// Sizes of the cross-entropy search.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Cem {
    /// Sequences per iteration (the current mean is one of them).
    pub population: usize,
    pub iterations: usize,
    /// Initial standard deviation of every duration (s).
    pub sigma_s: f64,
    pub seed: u64,
    /// Threads the population is evaluated on; the result does not depend on it.
    pub threads: usize,
}

/// Most sequences per iteration of a search.
pub const MAX_POPULATION: usize = 10_000;
/// Most iterations of a search.
pub const MAX_ITERATIONS: usize = 10_000;
/// Largest initial standard deviation of the durations (s).
pub const MAX_SIGMA_S: f64 = 10.0;

impl Cem {
    /// The sizes within their bounds: `population` 5 to [`MAX_POPULATION`],
    /// `iterations` 1 to [`MAX_ITERATIONS`], `sigma_s` positive and at most
    /// [`MAX_SIGMA_S`], `threads` 1 to [`crate::rundir::MAX_THREADS`].
    pub fn validate(&self) -> Result<()> {
        if !(5..=MAX_POPULATION).contains(&self.population) {
            return Err(Error::invalid(
                &["population"],
                format!(
                    "`population` must be in 5..={MAX_POPULATION}, got {}",
                    self.population
                ),
            ));
        }
        if !(1..=MAX_ITERATIONS).contains(&self.iterations) {
            return Err(Error::invalid(
                &["iterations"],
                format!(
                    "`iterations` must be in 1..={MAX_ITERATIONS}, got {}",
                    self.iterations
                ),
            ));
        }
        if !(self.sigma_s.is_finite() && self.sigma_s > 0.0 && self.sigma_s <= MAX_SIGMA_S) {
            return Err(Error::invalid(
                &["sigma_s"],
                format!(
                    "`sigma_s` must be positive and at most {MAX_SIGMA_S} s, got {}",
                    self.sigma_s
                ),
            ));
        }
        crate::rundir::check_threads(self.threads, "threads")
    }
}

/// The search's answer.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Optimum {
    pub plan: BangBang,
    /// Its adjustment time on the nominal start (s).
    pub time_s: f64,
    /// Best time after each iteration (s).
    pub history: Vec<f64>,
}

/// The cross-entropy search from `start`; candidates are capped at `cap_s`.
pub fn search(
    model: &Model,
    robot: &Robot,
    start: &BangBang,
    cem: &Cem,
    cap_s: f64,
) -> Result<Optimum> {
    cem.validate()?;
    let threads = cem.threads.clamp(1, cem.population);
    let mut envs = (0..threads)
        .map(|_| Env::new(model, robot, EnvConfig::default()))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let mut rng = Rng::new(cem.seed);
    let mut mean = start.to_vec();
    let mut sigma = vec![cem.sigma_s; mean.len()];
    let elites = (cem.population / 5).max(2);
    let mut best = (evaluate(&mut envs[0], start, cap_s)?, start.clone());
    let mut history = Vec::with_capacity(cem.iterations);
    for _ in 0..cem.iterations {
        let mut pop: Vec<Vec<f64>> = vec![mean.clone()];
        while pop.len() < cem.population {
            pop.push(
                mean.iter()
                    .zip(&sigma)
                    .map(|(m, s)| (m + s * rng.normal()).max(0.0))
                    .collect(),
            );
        }
        let plans: Vec<BangBang> = pop
            .iter()
            .map(|v| BangBang::from_vec(start.first_sign, v))
            .collect();
        let costs = evaluate_all(&mut envs, &plans, cap_s)?;
        let mut order: Vec<usize> = (0..plans.len()).collect();
        order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)));
        if costs[order[0]] < best.0 {
            best = (costs[order[0]], plans[order[0]].clone());
        }
        history.push(best.0);
        for (j, (m, s)) in mean.iter_mut().zip(&mut sigma).enumerate() {
            let e: Vec<f64> = order[..elites].iter().map(|&i| pop[i][j]).collect();
            let mu = e.iter().sum::<f64>() / elites as f64;
            let var = e.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / elites as f64;
            *m = mu;
            // A floor on the spread keeps the search from freezing early.
            *s = var.sqrt().max(0.02);
        }
    }
    Ok(Optimum {
        plan: best.1,
        time_s: best.0,
        history,
    })
}

/// The convergence check of a search: the same search with twice the
/// population, then with twice the iterations (each, with the first result,
/// tells how much more work moves the best time).
pub fn convergence(
    model: &Model,
    robot: &Robot,
    start: &BangBang,
    cem: &Cem,
    cap_s: f64,
) -> Result<(Optimum, Optimum)> {
    cem.validate()?;
    let wide = Cem {
        population: 2 * cem.population,
        ..*cem
    };
    let long = Cem {
        iterations: 2 * cem.iterations,
        ..*cem
    };
    Ok((
        search(model, robot, start, &wide, cap_s)?,
        search(model, robot, start, &long, cap_s)?,
    ))
}

/// Costs of `plans`, split over the environments' threads, in order.
fn evaluate_all(envs: &mut [Env<'_>], plans: &[BangBang], cap_s: f64) -> Result<Vec<f64>> {
    let threads = envs.len();
    let results: Vec<Result<Vec<(usize, f64)>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = envs
            .iter_mut()
            .enumerate()
            .map(|(k, env)| {
                scope.spawn(move || {
                    (k..plans.len())
                        .step_by(threads)
                        .map(|i| Ok((i, evaluate(env, &plans[i], cap_s)?)))
                        .collect::<Result<Vec<_>>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a search thread panicked"))
            .collect()
    });
    let mut costs = vec![f64::INFINITY; plans.len()];
    for r in results {
        for (i, c) in r? {
            costs[i] = c;
        }
    }
    Ok(costs)
}
