//! Batches of episodes on all cores, and the push-tolerance search.
//!
//! Episode `i` of a batch always uses seed `episode_seed(seed, i)` and lands
//! at index `i`, so results do not depend on the number of threads.

use crate::control::Factory;
use crate::env::{Env, EnvConfig, Push};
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
        let next = AtomicUsize::new(0);
        let first_error = Mutex::new(None);
        let (send, receive) = std::sync::mpsc::channel::<(usize, Trace)>();
        let mut done: Vec<Trace> = Vec::with_capacity(n);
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
            // Traces arrive in any order; hand them on in episode order.
            let mut pending = std::collections::BTreeMap::new();
            for (i, trace) in receive {
                pending.insert(i, trace);
                while let Some(trace) = pending.remove(&done.len()) {
                    if let Err(e) = sink(&trace) {
                        next.store(n, Ordering::Relaxed);
                        first_error.lock().unwrap().get_or_insert(e);
                    }
                    done.push(trace);
                }
            }
        });
        if let Some(e) = first_error.into_inner().unwrap() {
            return Err(e);
        }
        assert_eq!(done.len(), n, "every episode ran");
        Ok(done)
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
    Ok((table2(name, &traces, tolerance), traces))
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
    let (next, ok, failed) = (
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
    );
    let first_error = Mutex::new(None);
    let cfg = EnvConfig {
        push: Some(push),
        ..batch.cfg
    };
    std::thread::scope(|scope| {
        for _ in 0..batch.threads.clamp(1, n) {
            let (next, ok, failed, first_error) = (&next, &ok, &failed, &first_error);
            scope.spawn(move || {
                let work = || -> Result<()> {
                    let mut env = Env::new(batch.model, batch.robot, cfg)?;
                    let mut ctrl = factory()?;
                    loop {
                        let decided = ok.load(Ordering::Relaxed) >= need
                            || failed.load(Ordering::Relaxed) > n - need;
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if decided || i >= n {
                            return Ok(());
                        }
                        let trace = crate::rollout::run_episode(
                            &mut env,
                            ctrl.as_mut(),
                            i,
                            episode_seed(seed, i),
                        )?;
                        if trace.recovered_since().is_some() {
                            ok.fetch_add(1, Ordering::Relaxed);
                        } else {
                            failed.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                };
                if let Err(e) = work() {
                    next.store(n, Ordering::Relaxed);
                    first_error.lock().unwrap().get_or_insert(e);
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().unwrap() {
        return Err(e);
    }
    Ok(ok.into_inner() >= need)
}

/// Prints a Table 2 row as a readable table.
pub fn print_row(row: &Table2) -> Result<()> {
    let stat = |s: &Option<crate::metrics::Stats>, unit: &str| match s {
        Some(s) => format!(
            "median {:.2}{unit}  mean {:.2}{unit}  p90 {:.2}{unit}",
            s.median, s.mean, s.p90
        ),
        None => "n/a (nothing recovered)".into(),
    };
    crate::outln!("controller              {}", row.controller)?;
    crate::outln!("task                    {}", row.task)?;
    crate::outln!(
        "episodes                {} ({} unstable)",
        row.episodes,
        row.unstable_episodes
    )?;
    crate::outln!("success rate            {:.1} %", 100.0 * row.success_rate)?;
    crate::outln!(
        "adjustment time         {}",
        stat(&row.adjustment_time_s, " s")
    )?;
    crate::outln!("swing periods           {}", stat(&row.swing_periods, ""))?;
    let effort = |s: &Option<crate::metrics::Stats>, unit: &str| match s {
        Some(s) => format!(
            "median {:.2}{unit}  mean {:.2}{unit}  p90 {:.2}{unit}",
            s.median, s.mean, s.p90
        ),
        None => "not recorded".into(),
    };
    crate::outln!(
        "actuator energy         {}",
        effort(&row.actuator_energy_j, " J")
    )?;
    crate::outln!(
        "peak hip torque         {}",
        effort(&row.peak_hip_torque_nm, " N·m")
    )?;
    crate::outln!(
        "action rate             {}",
        effort(&row.action_rate_per_s, " /s")
    )?;
    match row.push_success_rate {
        Some(r) => {
            crate::outln!(
                "push adjustment time    {}",
                stat(&row.push_adjustment_time_s, " s")
            )?;
            crate::outln!("success rate, pushed    {:.1} %", 100.0 * r)?;
        }
        None => crate::outln!("push adjustment time    not run (use --push F[@T])")?,
    }
    match row.push_tolerance_n {
        Some(f) => crate::outln!("push tolerance          {f:.1} N")?,
        None => crate::outln!("push tolerance          not run (use --tolerance)")?,
    }
    if let Some(w) = &row.worst_tolerance {
        crate::outln!(
            "worst-case tolerance    {:.1} N, push at {:.2} s along {}y (every {} s, {} N resolution)",
            w.force_n,
            w.time_s,
            if w.direction > 0.0 { "+" } else { "−" },
            w.search.step_s,
            w.search.resolution_n
        )?;
    }
    Ok(())
}
