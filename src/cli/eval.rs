//! `shellflip eval`: one controller's Table 2 row over seeded episodes.

use crate::control::mpc::MpcConfig;
use crate::env::{ActionMode, Push, Task};
use crate::error::{Error, Result};
use crate::eval::{default_threads, Batch, EvalPlan, WorstSearch};
use crate::log::EvalLog;
use crate::registry::{factory_with, ControllerKind};
use crate::robot::Robot;
use crate::rollout::Trace;
use std::path::{Path, PathBuf};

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
    #[arg(long, value_parser = super::flags::task_parser(), default_value_t = Task::Nominal)]
    pub task: Task,
    /// What an action commands: `swing` (the paper's one number, all hips
    /// together) or `joints` (eight servo targets; a controller of one number
    /// then commands every hip with it, knees straight; `docs/task.md`).
    #[arg(long, value_parser = super::flags::action_parser(), default_value_t = ActionMode::Swing)]
    pub action: ActionMode,
    /// The randomized task (implied) with the ranges of this JSON file (keys
    /// of `Randomization`, `docs/task.md`; a missing key keeps its default).
    #[arg(long, value_name = "FILE.json")]
    pub randomization: Option<std::path::PathBuf>,
    /// The terrain task (implied) with the terrain ranges of this JSON file
    /// (keys of `Terrain`, `docs/task.md`; a missing key keeps its default),
    /// or on a height map of your own: a PNG (grey levels) or a `.npy` array
    /// of heights in metres, seen from above, with --terrain-size.
    #[arg(long, value_name = "FILE.json|FILE.png|FILE.npy")]
    pub terrain: Option<std::path::PathBuf>,
    /// A height map's extent along x and y (m, 2–100 each): `X[,Y]` (one
    /// number: a square).
    #[arg(long, value_name = "X[,Y]", value_parser = parse_size)]
    pub terrain_size: Option<[f64; 2]>,
    /// A PNG height map: the height of its brightest grey above its darkest
    /// (m); a `.npy` map: the factor on its heights.
    #[arg(long, value_name = "M", default_value_t = 1.0)]
    pub terrain_height: f64,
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

/// `--controller`'s values: the registry's controllers, each with its help.
impl clap::ValueEnum for ControllerKind {
    fn value_variants<'a>() -> &'a [Self] {
        &ControllerKind::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        let help = match self {
            ControllerKind::Pid => "PID on the rocking amplitude",
            ControllerKind::Lqr => "LQR (LQG) on the linearized rocking",
            ControllerKind::Energy => "Energy pumping (Åström–Furuta)",
            ControllerKind::Swing => "The scripted swing (reference, no model)",
            ControllerKind::Bangbang => "Full-effort bang-bang pumping, the tuned classical law",
            ControllerKind::Mpc => "The sampling-MPC oracle (simulates ahead)",
            ControllerKind::Ddpg => "A trained DDPG policy (`--policy DIR`)",
        };
        Some(clap::builder::PossibleValue::new(self.name()).help(help))
    }
}

/// The `eval` flag that sets the MPC planner's field `setting`
/// (`mpc::MpcConfig`): `--mpc-` and the field's name, shortened where the
/// flag is (`horizon_s` → `--mpc-horizon`, `replan_every` → `--mpc-replan`).
pub fn mpc_flag(setting: &str) -> String {
    match setting {
        "horizon_s" => "--mpc-horizon".into(),
        "replan_every" => "--mpc-replan".into(),
        other => format!("--mpc-{}", other.replace('_', "-")),
    }
}

/// Runs `shellflip eval`.
pub fn run(args: Args) -> Result<()> {
    check(&args)?;
    let randomization = match &args.randomization {
        Some(path) => Some(crate::env::Randomization::from_file(path)?),
        None => None,
    };
    let (terrain, map) = terrain_of(&args)?;
    let (task, mut cfg) = crate::eval::task_env(args.task, randomization, terrain);
    cfg.action = args.action;
    let model = match &map {
        // The terrain task's falls, body and sensing on the user's ground,
        // the same in every episode: nothing is drawn into it.
        Some(map) => {
            cfg.terrain = None;
            crate::env::terrain::model(&args.mjcf, &crate::env::terrain::Source::Map(map.clone()))?
        }
        None => crate::env::terrain::task_model(&args.mjcf, &cfg)?,
    };
    let (task, cfg) = match map {
        Some(_) => (Task::Terrain, cfg),
        None => (task, cfg),
    };
    if let Some(p) = args.push {
        p.validate(cfg.time_limit_s)
            .map_err(|e| e.rename_settings(str::to_string).context("--push"))?;
    }
    let robot = Robot::new(&model)?;
    let (policy, mpc) = (args.policy.as_deref(), mpc_config(&args)?);
    let factory = factory_with(args.controller, policy, &model, &robot, mpc)?;
    let log_target = log_target(&args)?;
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
    let (plan, worst) = plan(&args);
    let mut log = LogSink::open(&args, task, &batch, &plan, log_target, live.as_ref())?;
    let sink = &mut |trace: &Trace| {
        log.trace(trace);
        Ok(())
    };
    let name = args.controller.name();
    let done = crate::eval::run(&batch, name, task, &factory, &plan, worst.as_ref(), sink)?;
    let log_error = log.finish(&done.row);
    print(&args, &done)?;
    match log_error {
        Some(e) => Err(e.context("the results above are complete, but the log was not written")),
        None => Ok(()),
    }
}

/// The episodes the flags ask for, and the worst-case search if asked.
fn plan(args: &Args) -> (EvalPlan, Option<WorstSearch>) {
    let plan = EvalPlan {
        episodes: args.episodes,
        seed: args.seed,
        push: args.push,
        tolerance: args.tolerance == Some(ToleranceKind::Paper),
    };
    let worst = (args.tolerance == Some(ToleranceKind::Worst)).then(|| WorstSearch {
        step_s: args.tolerance_step,
        resolution_n: args.tolerance_resolution,
        ..WorstSearch::default()
    });
    (plan, worst)
}

/// Prints the evaluation: its row as JSON (`--json`) or as a table with the real-time factor.
fn print(args: &Args, done: &crate::eval::Evaluation) -> Result<()> {
    if args.json {
        return crate::outln!("{}", serde_json::to_string(&done.row)?);
    }
    super::render::print_row(&done.row)?;
    match done.real_time_factor {
        Some(r) => {
            let rate = format!("{r:.2} (simulated s per wall s, per episode)");
            super::render::print_labelled(super::render::ROW_LABELS, &[("real-time factor", rate)])
        }
        None => Ok(()),
    }
}

/// The MPC planner's sizes the flags give (checked when the controller is `mpc`).
fn mpc_config(args: &Args) -> Result<MpcConfig> {
    let mpc = MpcConfig {
        samples: args.mpc_samples,
        horizon_s: args.mpc_horizon,
        replan_every: args.mpc_replan,
        knots: args.mpc_knots,
        noise: args.mpc_noise,
        threads: args.mpc_threads,
        seed: args.seed,
    };
    if args.controller == ControllerKind::Mpc {
        mpc.validate().map_err(|e| e.rename_settings(mpc_flag))?;
    }
    Ok(mpc)
}

/// The `--log` file, checked before any work: never an input or a non-file.
fn log_target(args: &Args) -> Result<Option<PathBuf>> {
    let Some(path) = &args.log else {
        return Ok(None);
    };
    // Every file the command reads: the model, the run directory's files,
    // the randomization ranges and the terrain file.
    let mut inputs = vec![args.mjcf.clone()];
    if let Some(dir) = &args.policy {
        inputs.extend(crate::rundir::run_files(dir));
    }
    inputs.extend(args.randomization.iter().cloned());
    inputs.extend(args.terrain.iter().cloned());
    let inputs: Vec<&Path> = inputs.iter().map(|p| p.as_path()).collect();
    crate::log::check_output(path, "--log", &inputs).map(Some)
}

/// What the log records about the evaluation besides its episodes.
fn run_info(
    args: &Args,
    task: Task,
    batch: &Batch<'_>,
    plan: &EvalPlan,
) -> Result<crate::log::RunInfo> {
    Ok(crate::log::RunInfo {
        controller: args.controller.name().to_string(),
        seed: args.seed,
        mjcf_text: crate::files::read_text(&args.mjcf, "the model", crate::files::MAX_MJCF_BYTES)?,
        parameters: serde_json::json!({
            "controller": args.controller.name(),
            "task": task.name(),
            "policy": args.policy,
            "env": batch.cfg,
            "plan": {"episodes": plan.episodes, "seed": plan.seed, "push": plan.push, "tolerance": plan.tolerance},
        }),
    })
}

/// The flags' values that no library type checks, refused before any work.
/// `X[,Y]`: two sides, or one for a square.
fn parse_size(s: &str) -> std::result::Result<[f64; 2], String> {
    let side = |v: &str| {
        v.trim()
            .parse::<f64>()
            .map_err(|_| format!("'{s}' is not X[,Y] in metres"))
    };
    match s.split_once(',') {
        Some((x, y)) => Ok([side(x)?, side(y)?]),
        None => side(s).map(|x| [x, x]),
    }
}

/// What `--terrain` names: terrain ranges (`.json`) or a height map (`.png`,
/// `.npy`, with `--terrain-size`), or a one-line error.
fn terrain_of(
    args: &Args,
) -> Result<(
    Option<crate::env::terrain::Terrain>,
    Option<crate::env::terrain::HeightMap>,
)> {
    let map_flags = args.terrain_size.is_some() || args.terrain_height != 1.0;
    let Some(path) = &args.terrain else {
        if map_flags {
            return Err(Error::new(
                "--terrain-size and --terrain-height need a height map: --terrain FILE.png or FILE.npy",
            ));
        }
        return Ok((None, None));
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("json") if map_flags => Err(Error::new(format!(
            "--terrain-size and --terrain-height are a height map's; {} is terrain ranges",
            path.display()
        ))),
        Some("json") => Ok((Some(crate::env::terrain::Terrain::from_file(path)?), None)),
        Some("png" | "npy") => {
            let size_m = args.terrain_size.ok_or_else(|| {
                Error::new(format!(
                    "the height map {} needs its size: --terrain-size X[,Y] (m)",
                    path.display()
                ))
            })?;
            let map = crate::env::terrain::HeightMap {
                file: path.clone(),
                size_m,
                height_m: args.terrain_height,
            };
            map.validate().map_err(|e| {
                Error::new(
                    e.replace("terrain map size_m", "--terrain-size")
                        .replace("terrain map height_m", "--terrain-height"),
                )
            })?;
            Ok((None, Some(map)))
        }
        _ => Err(Error::new(format!(
            "--terrain takes terrain ranges (FILE.json) or a height map (FILE.png, FILE.npy), got {}",
            path.display()
        ))),
    }
}

fn check(args: &Args) -> Result<()> {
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
    if let (Some(dir), ActionMode::Swing) = (&args.policy, args.action) {
        // A policy of the eight motors needs the joints mode's observation.
        if dir.is_dir() && crate::train::read_config(dir)?.schedule.action == ActionMode::Joints {
            return Err(Error::new(format!(
                "the policy in {} drives the eight motors (trained with --action joints): evaluate it with --action joints",
                dir.display()
            )));
        }
    }
    // The worst-case search's one validation, its fields named as the flags.
    WorstSearch {
        step_s: args.tolerance_step,
        resolution_n: args.tolerance_resolution,
        ..WorstSearch::default()
    }
    .validate()
    .map_err(|e| {
        e.rename_settings(|s| match s {
            "step_s" => "--tolerance-step".to_string(),
            "resolution_n" => "--tolerance-resolution".to_string(),
            other => other.to_string(),
        })
    })
}

/// The evaluation's log (a file, the live stream or both) while the batch
/// runs. A failing write (a full disk) stops the log, not the evaluation:
/// the results are printed, then the log's error is reported. A log not
/// finished is abandoned (its partial file removed) when this is dropped,
/// on every way out.
struct LogSink {
    log: Option<EvalLog>,
    /// The log file, if one is written.
    target: Option<PathBuf>,
    /// Why the log stopped, if it did.
    error: Option<Error>,
}

impl LogSink {
    /// The log of the evaluation: to the file `target`, to `live`, both, or
    /// neither (then it logs nothing).
    fn open(
        args: &Args,
        task: Task,
        batch: &Batch<'_>,
        plan: &EvalPlan,
        target: Option<PathBuf>,
        live: Option<&crate::log::Live>,
    ) -> Result<LogSink> {
        let log = match (&target, live) {
            (None, None) => None,
            _ => Some(EvalLog::create(
                target.as_deref(),
                live,
                &run_info(args, task, batch, plan)?,
                batch.model,
                batch.robot.edge_angle,
            )?),
        };
        Ok(LogSink {
            log,
            target,
            error: None,
        })
    }

    /// Logs one episode.
    fn trace(&mut self, trace: &Trace) {
        if let Some(l) = self.log.as_mut() {
            if let Err(e) = l.trace(trace) {
                self.error = Some(e);
                self.abandon();
            }
        }
    }

    /// Closes the log with the row; why the log was not written, if it was not.
    fn finish(mut self, row: &crate::metrics::Table2) -> Option<Error> {
        if let Some(l) = self.log.take() {
            if let Err(e) = l.finish(row) {
                if let Some(target) = &self.target {
                    let _ = std::fs::remove_file(crate::log::writer::partial_path(target));
                }
                self.error = Some(e);
            }
        }
        self.error.take()
    }

    /// Stops the log, removing what it wrote.
    fn abandon(&mut self) {
        if let Some(l) = self.log.take() {
            l.abandon();
        }
    }
}

impl Drop for LogSink {
    fn drop(&mut self) {
        self.abandon();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_refused_planner_size_names_an_eval_flag() {
        use clap::CommandFactory;
        #[derive(clap::Parser)]
        struct Eval {
            #[command(flatten)]
            args: crate::cli::eval::Args,
        }
        let longs: Vec<String> = Eval::command()
            .get_arguments()
            .filter_map(|a| a.get_long())
            .map(|l| format!("--{l}"))
            .collect();
        let ok = MpcConfig::default();
        let refused = [
            MpcConfig { samples: 1, ..ok },
            MpcConfig {
                horizon_s: 0.0,
                ..ok
            },
            MpcConfig {
                replan_every: 0,
                ..ok
            },
            MpcConfig { knots: 1, ..ok },
            MpcConfig { noise: -1.0, ..ok },
            MpcConfig { threads: 0, ..ok },
        ];
        for cfg in refused {
            let err = cfg.validate().unwrap_err();
            let [field] = err.settings() else {
                panic!("{err}: one setting expected");
            };
            let flag = mpc_flag(field);
            assert!(longs.contains(&flag), "{field}: no {flag}");
            let line = err.rename_settings(mpc_flag).to_string();
            assert!(line.starts_with(&flag), "{line}");
        }
    }
}
