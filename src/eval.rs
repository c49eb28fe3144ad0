//! Batches of episodes on all cores, and the push-tolerance search.
//!
//! Episode `i` of a batch always uses seed `episode_seed(seed, i)` and lands
//! at index `i`, so results do not depend on the number of threads.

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
pub type Factory<'a> = dyn Fn() -> Result<Box<dyn Controller>> + Sync + 'a;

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
    // Bisect on whole steps of the resolution: lo tolerated, hi not.
    let (mut lo, mut hi) = (0u32, (TOLERANCE_MAX_N / TOLERANCE_RESOLUTION_N) as u32);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if tolerated(mid as f64 * TOLERANCE_RESOLUTION_N)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(lo as f64 * TOLERANCE_RESOLUTION_N)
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
    /// Search the largest tolerated push (bisection, 0.5 N).
    #[arg(long)]
    pub tolerance: bool,
    /// Worker threads (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object with SPEC's keys instead of a table.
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
pub fn print_row(row: &Table2) {
    let stat = |s: &Option<crate::metrics::Stats>, unit: &str| match s {
        Some(s) => format!(
            "median {:.2}{unit}  mean {:.2}{unit}  p90 {:.2}{unit}",
            s.median, s.mean, s.p90
        ),
        None => "n/a (nothing recovered)".into(),
    };
    println!("controller              {}", row.controller);
    println!(
        "episodes                {} ({} unstable)",
        row.episodes, row.unstable_episodes
    );
    println!("success rate            {:.1} %", 100.0 * row.success_rate);
    println!(
        "adjustment time         {}",
        stat(&row.adjustment_time_s, " s")
    );
    println!("swing periods           {}", stat(&row.swing_periods, ""));
    match row.push_success_rate {
        Some(r) => {
            println!(
                "push adjustment time    {}",
                stat(&row.push_adjustment_time_s, " s")
            );
            println!("success rate, pushed    {:.1} %", 100.0 * r);
        }
        None => println!("push adjustment time    not run (use --push F[@T])"),
    }
    match row.push_tolerance_n {
        Some(f) => println!("push tolerance          {f:.1} N"),
        None => println!("push tolerance          not run (use --tolerance)"),
    }
}

/// Runs `shellflip eval`.
pub fn run(args: Args) -> Result<()> {
    if args.episodes == 0 {
        return Err(crate::error::Error::new("--episodes must be at least 1"));
    }
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let factory =
        crate::control::factory(&args.controller, args.policy.as_deref(), &model, &robot)?;
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg: EnvConfig::default(),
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
        tolerance: args.tolerance,
    };
    let mut log = match (&args.log, &live) {
        (None, None) => None,
        (path, live) => {
            let info = crate::log::RunInfo {
                controller: args.controller.clone(),
                seed: args.seed,
                mjcf_text: std::fs::read_to_string(&args.mjcf)?,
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
    let mut sink = |trace: &Trace| match log.as_mut() {
        Some(log) => log.trace(trace),
        None => Ok(()),
    };
    let (mut row, _traces) =
        evaluate_with(&batch, &args.controller, factory.as_ref(), &plan, &mut sink)?;
    if args.controller == "ddpg" {
        row.push_tolerance_rel = row.push_tolerance_n.map(|_| 1.0);
    }
    if let Some(log) = log {
        log.finish(&row)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&row)?);
    } else {
        print_row(&row);
    }
    Ok(())
}
