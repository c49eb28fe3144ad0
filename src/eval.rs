//! Batches of episodes on all cores, and the push-tolerance search.
//!
//! Episode `i` of a batch always uses seed `episode_seed(seed, i)` and lands
//! at index `i`, so results do not depend on the number of threads.

use crate::control::Factory;
use crate::env::{Env, EnvConfig, Push, Randomization, Task};
use crate::error::Result;
pub use crate::metrics::WorstSearch;
use crate::metrics::{table2, Table2, TolerancePoint, WorstTolerance};
use crate::rng::Rng;
use crate::robot::Robot;
use crate::rollout::{run_episode_with, Trace};
use crate::sim::Model;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The reset seed of episode `i` of a batch seeded with `seed`.
pub fn episode_seed(seed: u64, i: usize) -> u64 {
    Rng::derive(seed, i as u64).next_u64()
}

/// Worker threads to use by default: every core.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Where and how to run a batch.
#[derive(Clone, Copy)]
pub struct Batch<'a> {
    pub model: &'a Model,
    pub robot: &'a Robot,
    pub cfg: EnvConfig,
    pub threads: usize,
    /// Record body poses in the traces (for the 3D log).
    pub record_poses: bool,
}

impl Batch<'_> {
    /// Runs episodes `0..n` of seed `seed` (episode numbers offset by `first`),
    /// one `Data` per thread, and returns the traces in episode order.
    pub fn run(
        &self,
        factory: &Factory<'_>,
        seed: u64,
        n: usize,
        first: usize,
    ) -> Result<Vec<Trace>> {
        self.run_with(factory, seed, n, first, &mut |_| Ok(()))
    }

    /// [`Batch::run`], handing each trace to `sink` in episode order as soon as
    /// it and all before it are done (the calling thread writes logs while the
    /// workers simulate).
    pub fn run_with(
        &self,
        factory: &Factory<'_>,
        seed: u64,
        n: usize,
        first: usize,
        sink: &mut dyn FnMut(&Trace) -> Result<()>,
    ) -> Result<Vec<Trace>> {
        let mut done: Vec<Trace> = Vec::with_capacity(n);
        // Traces arrive in any order; hand them on in episode order.
        let mut pending = std::collections::BTreeMap::new();
        self.pool(factory, seed, n, first, &mut |i, trace| {
            pending.insert(i, trace);
            while let Some(trace) = pending.remove(&done.len()) {
                sink(&trace)?;
                done.push(trace);
            }
            Ok(true)
        })?;
        assert_eq!(done.len(), n, "every episode ran");
        Ok(done)
    }

    /// The thread pool every batch runs on: episodes `0..n` of seed `seed`
    /// (numbered from `first`), one `Env` and controller per thread, each
    /// trace handed to `take` on the calling thread as it arrives, with its
    /// index. Once `take` returns `false` or an error, no further episode
    /// starts and no further trace is taken; the first error is returned.
    fn pool(
        &self,
        factory: &Factory<'_>,
        seed: u64,
        n: usize,
        first: usize,
        take: &mut dyn FnMut(usize, Trace) -> Result<bool>,
    ) -> Result<()> {
        let next = AtomicUsize::new(0);
        let first_error = Mutex::new(None);
        let (send, receive) = std::sync::mpsc::channel::<(usize, Trace)>();
        std::thread::scope(|scope| {
            for _ in 0..self.threads.clamp(1, n.max(1)) {
                let send = send.clone();
                let (next, first_error) = (&next, &first_error);
                scope.spawn(move || {
                    let work = || -> Result<()> {
                        let mut env = Env::new(self.model, self.robot, self.cfg)?;
                        let mut ctrl = factory()?;
                        loop {
                            let i = next.fetch_add(1, Ordering::Relaxed);
                            if i >= n {
                                return Ok(());
                            }
                            let trace = run_episode_with(
                                &mut env,
                                ctrl.as_mut(),
                                first + i,
                                episode_seed(seed, i),
                                self.record_poses,
                            )?;
                            if send.send((i, trace)).is_err() {
                                return Ok(());
                            }
                        }
                    };
                    if let Err(e) = work() {
                        next.store(n, Ordering::Relaxed);
                        first_error.lock().unwrap().get_or_insert(e);
                    }
                });
            }
            drop(send);
            let mut taking = true;
            for (i, trace) in receive {
                if !taking {
                    continue;
                }
                let more = take(i, trace).unwrap_or_else(|e| {
                    first_error.lock().unwrap().get_or_insert(e);
                    false
                });
                if !more {
                    taking = false;
                    next.store(n, Ordering::Relaxed);
                }
            }
        });
        match first_error.into_inner().unwrap() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// The same batch with another push.
    pub fn with_push(&self, push: Option<Push>) -> Self {
        let mut b = *self;
        b.cfg.push = push;
        b
    }
}

/// What `eval` runs: `episodes` unpushed episodes, the same seeds again with
/// `push` if given, and the tolerance search if asked.
#[derive(Debug, Clone, Copy)]
pub struct EvalPlan {
    pub episodes: usize,
    pub seed: u64,
    pub push: Option<Push>,
    pub tolerance: bool,
}

/// Episodes per force in the tolerance search (the first of the batch's seeds).
pub const TOLERANCE_EPISODES: usize = 10;
/// A force is tolerated when at least this fraction of those episodes recover.
pub const TOLERANCE_SUCCESS: f64 = 0.9;
/// Largest force the search tries (N).
pub const TOLERANCE_MAX_N: f64 = 1000.0;
/// Bisection resolution (N).
pub const TOLERANCE_RESOLUTION_N: f64 = 0.5;

/// Runs the plan; returns the Table 2 row and every trace (unpushed first).
pub fn evaluate(
    batch: &Batch<'_>,
    name: &str,
    factory: &Factory<'_>,
    plan: &EvalPlan,
) -> Result<(Table2, Vec<Trace>)> {
    evaluate_with(batch, name, factory, plan, &mut |_| Ok(()))
}

/// [`evaluate`], handing every episode's trace to `sink` in order as it completes.
pub fn evaluate_with(
    batch: &Batch<'_>,
    name: &str,
    factory: &Factory<'_>,
    plan: &EvalPlan,
    sink: &mut dyn FnMut(&Trace) -> Result<()>,
) -> Result<(Table2, Vec<Trace>)> {
    let mut traces = batch
        .with_push(None)
        .run_with(factory, plan.seed, plan.episodes, 0, sink)?;
    if let Some(push) = plan.push {
        let pushed = batch.with_push(Some(push));
        traces.extend(pushed.run_with(factory, plan.seed, plan.episodes, plan.episodes, sink)?);
    }
    let tolerance = if plan.tolerance {
        let start = plan.push.map_or(1.0, |p| p.start_s);
        Some(push_tolerance(batch, factory, plan.seed, start)?)
    } else {
        None
    };
    let mut row = table2(name, &traces, tolerance);
    // The row names the task its episodes were drawn from (training's
    // validation and final evaluation too, not only `eval`'s).
    row.task = batch.cfg.task().name().to_string();
    Ok((row, traces))
}

/// What an evaluation found ([`run`]).
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The Table 2 row.
    pub row: Table2,
    /// Every trace of the plan, unpushed first.
    pub traces: Vec<Trace>,
    /// Simulated seconds per wall-clock second, per episode running at once;
    /// `None` with the tolerance search. Not part of the row: `compare`
    /// recomputes rows from logs, which have no clock.
    pub real_time_factor: Option<f64>,
}

/// The environment of an evaluation on `task`: the default one, with the
/// task's randomization and terrain, or with the ranges `randomization` or
/// `terrain` if given — which make it the randomized task (on the nominal
/// one) or the terrain task. Returns the task it is.
pub fn task_env(
    task: Task,
    randomization: Option<Randomization>,
    terrain: Option<crate::env::terrain::Terrain>,
) -> (Task, EnvConfig) {
    let task = if terrain.is_some() {
        Task::Terrain
    } else if randomization.is_some() && task == Task::Nominal {
        Task::Randomized
    } else {
        task
    };
    let cfg = EnvConfig {
        randomization,
        terrain,
        ..EnvConfig::default()
    };
    (task, cfg.with_task(task))
}

/// An evaluation of the controller `name` on `task`: the plan (each trace
/// handed to `sink` in order as it completes), then the worst-case push
/// search `worst` if given. A DDPG controller's tolerance is the reference
/// the others' are relative to: 1 of itself.
pub fn run(
    batch: &Batch<'_>,
    name: &str,
    task: Task,
    factory: &Factory<'_>,
    plan: &EvalPlan,
    worst: Option<&WorstSearch>,
    sink: &mut dyn FnMut(&Trace) -> Result<()>,
) -> Result<Evaluation> {
    let started = std::time::Instant::now();
    let (mut row, traces) = evaluate_with(batch, name, factory, plan, sink)?;
    let real_time_factor = (!plan.tolerance).then(|| {
        let simulated: f64 = traces
            .iter()
            .filter_map(|t| {
                t.samples
                    .last()
                    .map(|s| s.t - t.samples[0].t + 1.0 / batch.cfg.control_hz)
            })
            .sum();
        let at_once = batch.threads.clamp(1, traces.len().max(1)) as f64;
        simulated / started.elapsed().as_secs_f64() / at_once
    });
    if let Some(search) = worst {
        search.validate()?;
        row.worst_tolerance = worst_tolerance(batch, factory, plan.seed, search)?;
    }
    row.task = task.name().to_string();
    if name == "ddpg" {
        row.push_tolerance_rel = row.push_tolerance_n.map(|_| 1.0);
    }
    Ok(Evaluation {
        row,
        traces,
        real_time_factor,
    })
}

/// Largest push (N, along +y, 0.2 s from `start_s`) after which the controller
/// still recovers on [`TOLERANCE_SUCCESS`] of [`TOLERANCE_EPISODES`] seeded
/// starts, by bisection to [`TOLERANCE_RESOLUTION_N`]. 0 if even a zero push fails.
pub fn push_tolerance(
    batch: &Batch<'_>,
    factory: &Factory<'_>,
    seed: u64,
    start_s: f64,
) -> Result<f64> {
    let tolerated = |force: f64| -> Result<bool> {
        let b = batch.with_push(Some(Push::at(force, start_s)));
        let traces = Batch {
            record_poses: false,
            ..b
        }
        .run(factory, seed, TOLERANCE_EPISODES, 0)?;
        let ok = traces
            .iter()
            .filter(|t| t.recovered_since().is_some())
            .count();
        Ok(ok as f64 >= TOLERANCE_SUCCESS * TOLERANCE_EPISODES as f64 - 1e-9)
    };
    if !tolerated(0.0)? {
        return Ok(0.0);
    }
    if tolerated(TOLERANCE_MAX_N)? {
        return Ok(TOLERANCE_MAX_N);
    }
    largest_tolerated(
        TOLERANCE_MAX_N / TOLERANCE_RESOLUTION_N,
        TOLERANCE_RESOLUTION_N,
        tolerated,
    )
}

/// Bisection on whole steps of `resolution`: 0 is known tolerated, `steps`
/// steps is known not (or is the largest force tried); returns the largest
/// tolerated multiple of `resolution` found.
fn largest_tolerated(
    steps: f64,
    resolution: f64,
    mut tolerated: impl FnMut(f64) -> Result<bool>,
) -> Result<f64> {
    let (mut lo, mut hi) = (0u32, steps.round() as u32);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if tolerated(mid as f64 * resolution)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(lo as f64 * resolution)
}

/// Finest push-time step of the worst-case search (s): at most 2 000 push
/// times in a 20 s episode.
pub const TOLERANCE_MIN_STEP_S: f64 = 0.01;
/// Finest force resolution of the worst-case search (N).
pub const TOLERANCE_MIN_RESOLUTION_N: f64 = 0.01;

impl WorstSearch {
    /// The search within its bounds: `step_s` at least
    /// [`TOLERANCE_MIN_STEP_S`], `resolution_n` from
    /// [`TOLERANCE_MIN_RESOLUTION_N`] to `max_n`, `max_n` positive and at
    /// most [`TOLERANCE_MAX_N`] (all finite), so the push times and the
    /// bisection's steps stay few.
    pub fn validate(&self) -> Result<()> {
        use crate::error::Error;
        if !(self.step_s.is_finite() && self.step_s >= TOLERANCE_MIN_STEP_S) {
            return Err(Error::invalid(
                &["step_s"],
                format!(
                    "`step_s` must be at least {TOLERANCE_MIN_STEP_S} s, got {}",
                    self.step_s
                ),
            ));
        }
        if !(self.max_n.is_finite() && self.max_n > 0.0 && self.max_n <= TOLERANCE_MAX_N) {
            return Err(Error::invalid(
                &["max_n"],
                format!(
                    "`max_n` must be positive and at most {TOLERANCE_MAX_N} N, got {}",
                    self.max_n
                ),
            ));
        }
        if !(self.resolution_n.is_finite()
            && self.resolution_n >= TOLERANCE_MIN_RESOLUTION_N
            && self.resolution_n <= self.max_n)
        {
            return Err(Error::invalid(
                &["resolution_n"],
                format!(
                    "`resolution_n` must be from {TOLERANCE_MIN_RESOLUTION_N} N to {} N, got {}",
                    self.max_n, self.resolution_n
                ),
            ));
        }
        Ok(())
    }
}

/// The search's defaults: every 0.25 s, 5 N resolution, up to [`TOLERANCE_MAX_N`].
impl Default for WorstSearch {
    fn default() -> Self {
        WorstSearch {
            step_s: 0.25,
            resolution_n: 5.0,
            max_n: TOLERANCE_MAX_N,
        }
    }
}

/// The worst-case search on any tolerance test: `tolerated(force, t)` says
/// whether a push of `force` N (signed: the direction) starting at `t` s is
/// survived. For every time of `times` and both directions it bisects the
/// largest tolerated force (to `search.resolution_n`, up to `search.max_n`);
/// the worst is the smallest of them (ties: the earliest time, + before −).
/// `tolerated(0, _)` is assumed true (the caller checks the unpushed case).
pub fn worst_case(
    times: &[f64],
    search: &WorstSearch,
    mut tolerated: impl FnMut(f64, f64) -> Result<bool>,
) -> Result<WorstTolerance> {
    let steps = (search.max_n / search.resolution_n).floor();
    let mut curve = Vec::with_capacity(times.len());
    let mut worst = (f64::INFINITY, 0.0, 1.0);
    for &t in times {
        let mut side = |dir: f64| -> Result<f64> {
            if tolerated(dir * steps * search.resolution_n, t)? {
                return Ok(steps * search.resolution_n);
            }
            largest_tolerated(steps, search.resolution_n, |f| tolerated(dir * f, t))
        };
        let positive_n = side(1.0)?;
        let negative_n = side(-1.0)?;
        for (f, dir) in [(positive_n, 1.0), (negative_n, -1.0)] {
            if f < worst.0 {
                worst = (f, t, dir);
            }
        }
        curve.push(TolerancePoint {
            t_s: t,
            positive_n,
            negative_n,
        });
    }
    Ok(WorstTolerance {
        force_n: if times.is_empty() { 0.0 } else { worst.0 },
        time_s: worst.1,
        direction: worst.2,
        search: *search,
        curve,
    })
}

/// `eval --tolerance worst` on the real model: push times every
/// `search.step_s` from 0 while a push can still act on one of the
/// [`TOLERANCE_EPISODES`] starts (before the last of them ends unpushed), a
/// force tolerated when ≥ [`TOLERANCE_SUCCESS`] of those starts still recover.
/// `None` when even the unpushed starts do not recover often enough.
pub fn worst_tolerance(
    batch: &Batch<'_>,
    factory: &Factory<'_>,
    seed: u64,
    search: &WorstSearch,
) -> Result<Option<WorstTolerance>> {
    let plain = batch
        .with_push(None)
        .run(factory, seed, TOLERANCE_EPISODES, 0)?;
    let recovered = plain
        .iter()
        .filter(|t| t.recovered_since().is_some())
        .count();
    if (recovered as f64) < TOLERANCE_SUCCESS * TOLERANCE_EPISODES as f64 - 1e-9 {
        return Ok(None);
    }
    let end = plain
        .iter()
        .filter_map(|t| t.samples.last().map(|s| s.t))
        .fold(0.0, f64::max);
    let times: Vec<f64> = (0..)
        .map(|k| k as f64 * search.step_s)
        .take_while(|&t| t < end)
        .collect();
    worst_case(&times, search, |force, t| {
        survives(batch, factory, seed, Push::at(force, t))
    })
    .map(Some)
}

/// Whether ≥ [`TOLERANCE_SUCCESS`] of the [`TOLERANCE_EPISODES`] seeded starts
/// recover with `push`. Stops as soon as the answer is certain (enough
/// failures, or enough recoveries), which does not change it: each episode's
/// outcome depends on its seed only.
fn survives(batch: &Batch<'_>, factory: &Factory<'_>, seed: u64, push: Push) -> Result<bool> {
    let n = TOLERANCE_EPISODES;
    let need = (TOLERANCE_SUCCESS * n as f64 - 1e-9).ceil() as usize;
    let (mut ok, mut failed) = (0, 0);
    let pushed = Batch {
        record_poses: false,
        ..batch.with_push(Some(push))
    };
    pushed.pool(factory, seed, n, 0, &mut |_, trace| {
        if trace.recovered_since().is_some() {
            ok += 1;
        } else {
            failed += 1;
        }
        Ok(ok < need && failed <= n - need)
    })?;
    Ok(ok >= need)
}
