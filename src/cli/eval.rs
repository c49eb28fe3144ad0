//! `shellflip eval`: one controller's Table 2 row over seeded episodes.

use super::controllers::{factory_with, ControllerKind};
use crate::control::mpc::MpcConfig;
use crate::env::{Push, Task};
use crate::error::{Error, Result};
use crate::eval::{
    default_threads, evaluate_with, print_row, worst_tolerance, Batch, EvalPlan, WorstSearch,
};
use crate::robot::Robot;
use crate::rollout::Trace;

/// Arguments of `shellflip eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: std::path::PathBuf,
    /// Which controller (`mpc` is the sampling-MPC oracle, `ddpg` a trained policy).
    #[arg(long, value_enum)]
    pub controller: ControllerKind,
    /// Run directory of a trained policy (for --controller ddpg).
    #[arg(long)]
    pub policy: Option<std::path::PathBuf>,
    /// Number of seeded episodes (without a push; as many again with --push).
    #[arg(long, default_value_t = 20)]
    pub episodes: usize,
    /// Seed of the batch: episode i starts from episode_seed(seed, i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The task: `nominal` (Table 2's), `randomized` (random falls, body,
    /// ground, sensing) or `terrain` (the randomized task on generated
    /// rough ground, stones, stairs and slopes; `docs/task.md`).
    #[arg(long, value_parser = super::task_parser(), default_value_t = Task::Nominal)]
    pub task: Task,
    /// The randomized task (implied) with the ranges of this JSON file (keys
    /// of `Randomization`, `docs/task.md`; a missing key keeps its default).
    #[arg(long, value_name = "FILE.json")]
    pub randomization: Option<std::path::PathBuf>,
    /// The terrain task (implied) with the terrain ranges of this JSON file
    /// (keys of `Terrain`, `docs/task.md`; a missing key keeps its default).
    #[arg(long, value_name = "FILE.json")]
    pub terrain: Option<std::path::PathBuf>,
    /// Also run every episode with a push of F newtons at T s (default 1.0): `F[@T]`.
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

/// Runs `shellflip eval`.
pub fn run(args: Args) -> Result<()> {
    use crate::rundir::MAX_EPISODES;
    if args.episodes == 0 || args.episodes > MAX_EPISODES {
        return Err(Error::new(format!(
            "--episodes must be at least 1 and at most {MAX_EPISODES}, got {}",
            args.episodes
        )));
    }
    if let Some(n) = args.threads {
        crate::rundir::check_threads(n, "threads")?;
    }
    let task = if args.terrain.is_some() {
        Task::Terrain
    } else if args.randomization.is_some() {
        Task::Randomized
    } else {
        args.task
    };
    let cfg = crate::env::EnvConfig {
        randomization: match &args.randomization {
            Some(path) => Some(crate::env::Randomization::from_file(path)?),
            None => task.config().randomization,
        },
        terrain: match &args.terrain {
            Some(path) => Some(crate::env::terrain::Terrain::from_file(path)?),
            None => task.config().terrain,
        },
        ..crate::env::EnvConfig::default()
    };
    if let Some(p) = args.push {
        p.validate(cfg.time_limit_s)
            .map_err(|e| e.rename_settings(str::to_string).context("--push"))?;
    }
    let model = crate::env::terrain::task_model(&args.mjcf, &cfg)?;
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
        return Err(Error::new(
            "--tolerance-step must be a positive number of seconds",
        ));
    }
    if !(search.resolution_n.is_finite() && search.resolution_n > 0.0) {
        return Err(Error::new(
            "--tolerance-resolution must be a positive number of newtons",
        ));
    }
    let factory = factory_with(args.controller, args.policy.as_deref(), &model, &robot, mpc)?;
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
                controller: args.controller.name().to_string(),
                seed: args.seed,
                mjcf_text: crate::files::read_text(
                    &args.mjcf,
                    "the model",
                    crate::files::MAX_MJCF_BYTES,
                )?,
                parameters: serde_json::json!({
                    "controller": args.controller.name(),
                    "task": task.name(),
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
    let evaluated = evaluate_with(
        &batch,
        args.controller.name(),
        factory.as_ref(),
        &plan,
        &mut sink,
    );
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
    row.task = task.name().to_string();
    if args.controller == ControllerKind::Ddpg {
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
