//! Batches of episodes on all cores, and the push-tolerance search.
//!
//! Episode `i` of a batch always uses seed `episode_seed(seed, i)` and lands
//! at index `i`, so results do not depend on the number of threads.

use crate::control::mpc::MpcConfig;
use crate::control::Controller;
use crate::env::{Env, EnvConfig, Push};
use crate::error::Result;
use crate::metrics::{table2, Table2};
use crate::rng::Rng;
use crate::robot::Robot;
use crate::rollout::{run_episode_with, Trace};
use crate::sim::Model;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Builds a fresh controller; called once per worker thread.
pub type Factory<'a> = dyn Fn() -> Result<Box<dyn Controller + 'a>> + Sync + 'a;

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

/// The worst-case disturbance search's settings (`eval --tolerance worst`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WorstSearch {
    /// Push start times are 0, step, 2·step, ... while a push can still act (s).
    pub step_s: f64,
    /// Bisection resolution of every point of the curve (N).
    pub resolution_n: f64,
    /// Largest force tried (N).
    pub max_n: f64,
}

impl Default for WorstSearch {
    fn default() -> Self {
        WorstSearch {
            step_s: 0.25,
            resolution_n: 5.0,
            max_n: TOLERANCE_MAX_N,
        }
    }
}

/// The tolerated force of one push start time, for both directions (N).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TolerancePoint {
    /// Push start (s).
    pub t_s: f64,
    /// Largest tolerated push along +y (N).
    pub positive_n: f64,
    /// Largest tolerated push along −y (N, as a magnitude).
    pub negative_n: f64,
}

/// The result of the worst-case search: the tolerated force at the worst push
/// time and direction, and the whole curve.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorstTolerance {
    /// The smallest tolerated force over all push times and both directions (N).
    pub force_n: f64,
    /// When that push starts (s).
    pub time_s: f64,
    /// +1 for a push along +y, −1 along −y.
    pub direction: f64,
    /// Tolerated force per push time.
    pub curve: Vec<TolerancePoint>,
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

/// Arguments of `shellflip eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: std::path::PathBuf,
    /// Which controller: pid, lqr, energy, swing (the scripted reference) or ddpg.
    #[arg(long)]
    pub controller: String,
    /// Run directory of a trained policy (for --controller ddpg).
    #[arg(long)]
    pub policy: Option<std::path::PathBuf>,
    /// Number of seeded episodes (without a push; as many again with --push).
    #[arg(long, default_value_t = 20)]
    pub episodes: usize,
    /// Seed of the batch: episode i starts from episode_seed(seed, i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also run every episode with a push of F newtons at T s (default 1.0): F[@T].
    #[arg(long, value_parser = parse_push)]
    pub push: Option<Push>,
    /// Search the largest tolerated push: `paper` (the default without a value:
    /// a push at the --push time, 1.0 s without it, along +y, bisection to 0.5 N)
    /// or `worst` (every push time and both directions; the force tolerated at the worst one).
    #[arg(long, value_enum, num_args = 0..=1, default_missing_value = "paper")]
    pub tolerance: Option<ToleranceKind>,
    /// Push-time step of `--tolerance worst` (s).
    #[arg(long, default_value_t = WorstSearch::default().step_s)]
    pub tolerance_step: f64,
    /// Force resolution of `--tolerance worst` (N).
    #[arg(long, default_value_t = WorstSearch::default().resolution_n)]
    pub tolerance_resolution: f64,
    /// MPC: action sequences rolled out per re-plan.
    #[arg(long, default_value_t = MpcConfig::default().samples)]
    pub mpc_samples: usize,
    /// MPC: look-ahead horizon (s).
    #[arg(long, default_value_t = MpcConfig::default().horizon_s)]
    pub mpc_horizon: f64,
    /// MPC: re-plan every this many control steps.
    #[arg(long, default_value_t = MpcConfig::default().replan_every)]
    pub mpc_replan: usize,
    /// MPC: spline knots over the horizon.
    #[arg(long, default_value_t = MpcConfig::default().knots)]
    pub mpc_knots: usize,
    /// MPC: standard deviation of the knot perturbations (action units).
    #[arg(long, default_value_t = MpcConfig::default().noise)]
    pub mpc_noise: f64,
    /// MPC: threads per episode for the rollouts (on top of --threads episodes at once).
    #[arg(long, default_value_t = MpcConfig::default().threads)]
    pub mpc_threads: usize,
    /// Worker threads (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object with the metric names of `docs/task.md` as keys instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write every episode (state, events, 3D) to this MCAP file, for Foxglove and `compare`.
    #[arg(long)]
    pub log: Option<std::path::PathBuf>,
    /// Also stream the log's channels to Foxglove over WebSocket on ADDR
    /// (default 127.0.0.1:8765) while the batch runs.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = crate::log::live::DEFAULT_ADDR,
          value_parser = crate::log::live::parse_addr)]
    pub live: Option<std::net::SocketAddr>,
}

/// Which push tolerance `eval --tolerance` searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ToleranceKind {
    /// The paper's: one push time, one direction.
    Paper,
    /// The worst case over push times and directions.
    Worst,
}

/// Parses `F` or `F@T` (newtons, seconds) into a standard-length push.
pub fn parse_push(s: &str) -> std::result::Result<Push, String> {
    let bad = || format!("expected F or F@T (newtons, seconds), e.g. 10 or 10@1.5; got '{s}'");
    let (f, t) = match s.split_once('@') {
        Some((f, t)) => (f, t.parse::<f64>().map_err(|_| bad())?),
        None => (s, 1.0),
    };
    let f: f64 = f.parse().map_err(|_| bad())?;
    if !f.is_finite() || !t.is_finite() || t < 0.0 {
        return Err(bad());
    }
    Ok(Push::at(f, t))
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
            "worst-case tolerance    {:.1} N, push at {:.2} s along {}y",
            w.force_n,
            w.time_s,
            if w.direction > 0.0 { "+" } else { "−" }
        )?;
    }
    Ok(())
}

/// Runs `shellflip eval`.
pub fn run(args: Args) -> Result<()> {
    use crate::error::Error;
    use crate::rundir::MAX_EPISODES;
    if args.episodes == 0 || args.episodes > MAX_EPISODES {
        return Err(Error::new(format!(
            "--episodes must be at least 1 and at most {MAX_EPISODES}, got {}",
            args.episodes
        )));
    }
    if let Some(n) = args.threads {
        crate::rundir::check_threads(n, "--threads")?;
    }
    let cfg = EnvConfig::default();
    if let Some(p) = args.push {
        p.validate(cfg.time_limit_s)
            .map_err(|e| Error::new(format!("--push: {e}")))?;
    }
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let mpc = MpcConfig {
        samples: args.mpc_samples,
        horizon_s: args.mpc_horizon,
        replan_every: args.mpc_replan,
        knots: args.mpc_knots,
        noise: args.mpc_noise,
        threads: args.mpc_threads,
        seed: args.seed,
    };
    let search = WorstSearch {
        step_s: args.tolerance_step,
        resolution_n: args.tolerance_resolution,
        ..WorstSearch::default()
    };
    if !(search.step_s.is_finite() && search.step_s > 0.0) {
        return Err(crate::error::Error::new(
            "--tolerance-step must be a positive number of seconds",
        ));
    }
    if !(search.resolution_n.is_finite() && search.resolution_n > 0.0) {
        return Err(crate::error::Error::new(
            "--tolerance-resolution must be a positive number of newtons",
        ));
    }
    let factory = crate::control::factory_with(
        &args.controller,
        args.policy.as_deref(),
        &model,
        &robot,
        mpc,
    )?;
    // Check the output before any work: never replace an input or a non-file.
    let log_target = match &args.log {
        Some(path) => {
            let mut inputs = vec![args.mjcf.clone()];
            if let Some(dir) = &args.policy {
                inputs.extend(crate::rundir::run_files(dir));
            }
            let inputs: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
            Some(crate::log::check_output(path, "--log", &inputs)?)
        }
        None => None,
    };
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg,
        threads: args.threads.unwrap_or_else(default_threads),
        record_poses: args.log.is_some() || args.live.is_some(),
    };
    let live = args.live.map(crate::log::Live::start).transpose()?;
    if let Some(l) = &live {
        eprintln!("live: Foxglove WebSocket on ws://{}", l.addr());
    }
    let plan = EvalPlan {
        episodes: args.episodes,
        seed: args.seed,
        push: args.push,
        tolerance: args.tolerance == Some(ToleranceKind::Paper),
    };
    let mut log = match (&log_target, &live) {
        (None, None) => None,
        (path, live) => {
            let info = crate::log::RunInfo {
                controller: args.controller.clone(),
                seed: args.seed,
                mjcf_text: crate::files::read_text(
                    &args.mjcf,
                    "the model",
                    crate::files::MAX_MJCF_BYTES,
                )?,
                parameters: serde_json::json!({
                    "controller": args.controller,
                    "policy": args.policy,
                    "env": batch.cfg,
                    "plan": {"episodes": plan.episodes, "seed": plan.seed, "push": plan.push, "tolerance": plan.tolerance},
                }),
            };
            Some(crate::log::EvalLog::create(
                path.as_deref(),
                live.as_ref(),
                &info,
                &model,
                robot.edge_angle,
            )?)
        }
    };
    // A failing log (a full disk) does not stop the evaluation: the results
    // are printed, then the log's error is reported and its partial file removed.
    let mut log_error: Option<Error> = None;
    let mut sink = |trace: &Trace| {
        if let Some(l) = log.as_mut() {
            if let Err(e) = l.trace(trace) {
                log_error = Some(e);
                if let Some(l) = log.take() {
                    l.abandon();
                }
            }
        }
        Ok(())
    };
    let started = std::time::Instant::now();
    let evaluated = evaluate_with(&batch, &args.controller, factory.as_ref(), &plan, &mut sink);
    let (mut row, traces) = match evaluated {
        Ok(r) => r,
        Err(e) => {
            if let Some(l) = log.take() {
                l.abandon();
            }
            return Err(e);
        }
    };
    // Simulated seconds per wall-clock second, per episode running at once
    // (not part of the row: `compare` recomputes rows from logs, which have no clock).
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
    if args.tolerance == Some(ToleranceKind::Worst) {
        match worst_tolerance(&batch, factory.as_ref(), args.seed, &search) {
            Ok(w) => row.worst_tolerance = w,
            Err(e) => {
                if let Some(l) = log.take() {
                    l.abandon();
                }
                return Err(e);
            }
        }
    }
    if args.controller == "ddpg" {
        row.push_tolerance_rel = row.push_tolerance_n.map(|_| 1.0);
    }
    if let Some(l) = log {
        if let Err(e) = l.finish(&row) {
            if let Some(target) = &log_target {
                let _ = std::fs::remove_file(crate::log::writer::partial_path(target));
            }
            log_error = Some(e);
        }
    }
    if args.json {
        crate::outln!("{}", serde_json::to_string(&row)?)?;
    } else {
        print_row(&row)?;
        if let Some(r) = real_time_factor {
            crate::outln!("real-time factor        {r:.2} (simulated s per wall s, per episode)")?;
        }
    }
    match log_error {
        Some(e) => Err(e.context("the results above are complete, but the log was not written")),
        None => Ok(()),
    }
}
