//! `shellflip train`: the flags of a DDPG run and what the command does
//! with them — a new run or `--resume`, Ctrl-C, the closing message. The
//! run itself is [`crate::train`].

use super::flags::Flags;
use crate::ddpg::Hyper;
use crate::error::{Error, ErrorKind, Result};
use crate::log::Live;
use crate::train::{Config, Event, Options, Outcome, Schedule, Trained, FINAL_EPISODES};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments of `shellflip train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: PathBuf,
    /// Run directory to create (default: `runs/<UTC time>`); it must not hold a run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seed of everything random in the run (weights, noise, minibatches, starts).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue the run in DIR from its checkpoint (from step 0 if it has
    /// none yet); seed, threads and hyperparameters come from DIR/config.json:
    /// a flag that contradicts it is an error, except a larger --steps, which
    /// extends the run.
    #[arg(long, conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// Start the run's networks from the finished run in RUNDIR
    /// (fine-tuning): its policy (best validated actor) as actor and target
    /// actor, its critic and target critic; the optimizers start afresh, the
    /// replay empty, with the usual warm-up. The networks' sizes and action
    /// mode must be RUNDIR's; RUNDIR is only read. Recorded in config.json.
    #[arg(long, value_name = "RUNDIR")]
    pub init_from: Option<PathBuf>,
    /// Torch threads for the network updates (default 1: the networks are
    /// small and a second OpenMP thread only contends with the physics; see
    /// docs/ddpg.md). Same seed and thread count give the same run.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also stream train.mcap's channels to Foxglove over WebSocket on ADDR
    /// (default 127.0.0.1:8765) while training.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = crate::log::live::DEFAULT_ADDR,
          value_parser = crate::log::live::parse_addr)]
    pub live: Option<std::net::SocketAddr>,
    /// Episodes of the final evaluation (eval.json), on the seeds of `eval --seed 0`.
    #[arg(long, default_value_t = FINAL_EPISODES)]
    pub final_episodes: usize,
    /// The learner's flags: one per [`Hyper`] field.
    #[command(flatten)]
    pub hyper: Flags<Hyper>,
    /// The schedule's flags: one per [`Schedule`] field.
    #[command(flatten)]
    pub schedule: Flags<Schedule>,
    /// The flags given on the command line (clap's ids) with their values,
    /// filled by [`given_flags`]: checked against config.json on resume.
    #[arg(skip)]
    pub given: Vec<(String, serde_json::Value)>,
}

/// The flags given on the command line, as (clap's id, value as JSON in the
/// shape config.json holds it): what `--resume` checks against the run.
pub fn given_flags(m: &clap::ArgMatches, a: &Args) -> Vec<(String, serde_json::Value)> {
    let hyper = serde_json::to_value(&a.hyper.0).unwrap_or_default();
    let schedule = serde_json::to_value(&a.schedule.0).unwrap_or_default();
    m.ids()
        .filter_map(|id| {
            let id = id.as_str();
            let value = match id {
                "seed" => serde_json::json!(a.seed),
                "threads" => serde_json::json!(a.threads),
                "final_episodes" => serde_json::json!(a.final_episodes),
                "init_from" => serde_json::json!(a.init_from),
                other => hyper.get(other).or_else(|| schedule.get(other))?.clone(),
            };
            let typed = m.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
            typed.then(|| (id.to_string(), value))
        })
        .collect()
}

/// Applies the flags given with `--resume` (`given`: each flag's id, as
/// clap names it, and its value as JSON) to the run's `config`: a flag equal
/// to the config is fine, a larger `--steps` extends the run, anything else
/// that differs is an error.
pub fn apply_resume_flags(
    config: &mut Config,
    given: &[(String, serde_json::Value)],
) -> Result<()> {
    let hyper = serde_json::to_value(&config.hyper)?;
    let schedule = serde_json::to_value(&config.schedule)?;
    for (id, value) in given {
        let flag = super::flags::flag(id);
        let current = match id.as_str() {
            "seed" => serde_json::json!(config.seed),
            "threads" => serde_json::json!(config.threads),
            "final_episodes" => serde_json::json!(config.final_episodes),
            "init_from" => {
                let given = value.as_str().and_then(|p| std::fs::canonicalize(p).ok());
                let recorded = config.init_from.as_ref().map(|w| &w.run);
                if given.as_ref() != recorded {
                    let was = recorded.map_or("none".into(), |r| r.display().to_string());
                    return Err(Error::new(format!(
                        "{flag} {} contradicts the run's config.json (`init_from`: {was}): a resumed run keeps its start",
                        value.as_str().unwrap_or_default()
                    )));
                }
                continue;
            }
            // Off (0), it is left out of config.json; still a setting to compare.
            "stop_when_done" => serde_json::json!(config.schedule.stop_when_done),
            "steps" => {
                let want = value.as_u64().unwrap_or(0);
                let steps = &mut config.schedule.steps;
                if want < *steps {
                    return Err(Error::new(format!(
                        "{flag} {want} is below the run's {steps} (config.json): a run can be extended, not shortened"
                    )));
                }
                *steps = want;
                continue;
            }
            other => match hyper.get(other).or_else(|| schedule.get(other)) {
                Some(v) => v.clone(),
                None => {
                    return Err(Error::new(format!(
                        "{flag} cannot be given with --resume: the run's settings come from its config.json"
                    )))
                }
            },
        };
        if *value != current {
            return Err(Error::new(format!(
                "{flag} {} contradicts the run's config.json ({current}): a resumed run keeps its settings; only a larger --steps extends it",
                show(value)
            )));
        }
    }
    Ok(())
}

/// A flag's value as typed (lists comma-separated).
fn show(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Array(a) => a.iter().map(show).collect::<Vec<_>>().join(","),
        other => other.to_string(),
    }
}

/// A run directory's refusal (`crate::rundir`) with the flags that get past
/// it; other errors unchanged.
fn with_hint(e: Error, dir: &Path) -> Error {
    let d = dir.display();
    let hint = match e.kind() {
        ErrorKind::RunExists => format!("continue it with --resume {d} or choose another --out"),
        ErrorKind::NotEmpty => "choose a new or empty --out".to_string(),
        ErrorKind::NoRun => format!("start one with --out {d}"),
        _ => return e,
    };
    Error::of_kind(e.kind(), format!("{e}; {hint}"))
}

/// Set by the Ctrl-C handler.
static STOP: AtomicBool = AtomicBool::new(false);

/// Runs `shellflip train`.
pub fn run(args: Args) -> Result<()> {
    ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst))
        .map_err(|e| Error::new(format!("installing the Ctrl-C handler: {e}")))?;
    let live = args.live.map(Live::start).transpose()?;
    if let Some(l) = &live {
        eprintln!("live: Foxglove WebSocket on ws://{}", l.addr());
    }
    let bar = Bar::default();
    let report = |e: crate::train::Event<'_>| bar.show(e);
    let opts = Options {
        stop: &STOP,
        stop_after_steps: None,
        report: Some(&report),
        final_episodes: args.final_episodes,
        live: live.as_ref(),
    };
    let (dir, outcome) = match &args.resume {
        Some(dir) => {
            let amend = |c: &mut Config| apply_resume_flags(c, &args.given);
            (
                dir.clone(),
                crate::train::resume_with(&args.mjcf, dir, amend, &opts)
                    .map_err(|e| with_hint(e, dir))?,
            )
        }
        None => {
            let dir = args
                .out
                .clone()
                .unwrap_or_else(crate::rundir::default_run_dir);
            let threads = args.threads.unwrap_or(1);
            let (hyper, schedule) = (args.hyper.0.clone(), args.schedule.0.clone());
            let init_from = args.init_from.as_deref();
            let outcome = crate::train::start_from(
                &args.mjcf, &dir, init_from, args.seed, threads, hyper, schedule, &opts,
            );
            (dir.clone(), outcome.map_err(|e| with_hint(e, &dir))?)
        }
    };
    match outcome {
        Outcome::Interrupted { env_steps } => crate::outln!(
            "interrupted after {env_steps} env steps; checkpoint saved. Continue with: shellflip train {} --resume {}",
            args.mjcf.display(),
            dir.display()
        ),
        Outcome::Finished(row) => print_finished(bar.trained.take().as_ref(), &row),
    }
}

/// The closing summary of a finished run: what it trained, then the final
/// evaluation's row.
fn print_finished(trained: Option<&Trained>, row: &crate::metrics::Table2) -> Result<()> {
    if let Some(t) = trained {
        crate::outln!(
            "trained {} episodes, {} env steps ({} updates) in {:.0} s: {:.0} env steps/s with learning; run in {}",
            t.episodes,
            t.env_steps,
            t.updates,
            t.wall_s,
            t.steps_per_s,
            t.dir.display()
        )?;
        crate::outln!(
            "final evaluation, {} held-out seeds (batch seed {}, as eval's default):",
            t.final_episodes,
            t.final_seed
        )?;
    }
    super::render::print_row(row)
}

/// The run's progress on the terminal: a progress bar on stderr, with the
/// validations and restarts as lines above it.
#[derive(Default)]
struct Bar {
    bar: std::cell::OnceCell<indicatif::ProgressBar>,
    /// What the run reported when its training ended (printed with the final row).
    trained: std::cell::RefCell<Option<Trained>>,
}

impl Bar {
    /// Renders one event of the run.
    fn show(&self, e: Event<'_>) {
        let bar = || self.bar.get_or_init(indicatif::ProgressBar::hidden);
        // A closed stderr must not stop training.
        let say = |line: String| {
            bar().suspend(|| {
                use std::io::Write;
                let _ = writeln!(std::io::stderr(), "{line}");
            })
        };
        match e {
            Event::Started { env_steps, steps } => {
                let b = indicatif::ProgressBar::new(steps);
                if let Ok(style) = indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:28}] {human_pos}/{human_len} env steps, {per_sec}, ETA {eta} | {msg}",
                ) {
                    b.set_style(style.progress_chars("=> "));
                }
                b.set_position(env_steps);
                b.reset_eta();
                let _ = self.bar.set(b);
            }
            Event::Episode { env_steps, status } => {
                bar().set_position(env_steps);
                bar().set_message(status.to_string());
            }
            Event::Validation(v) => {
                let median = v.median_s.map_or("-".into(), |m| format!("{m:.2} s"));
                say(format!(
                    "validation at {} env steps: recovered {:.0} %, median adjustment {median}",
                    v.env_steps,
                    100.0 * v.success_rate
                ));
            }
            Event::Done { env_steps, steps } => say(format!(
                "done at {env_steps} env steps: the best validation has stopped improving (--resume trains on to {steps})"
            )),
            Event::Restart { number, restart } => say(format!(
                "restart {number} at {} env steps: {}; new weights, replay and warm-up",
                restart.env_steps, restart.why
            )),
            Event::Stopped => bar().abandon(),
            Event::Trained(t) => {
                bar().finish_and_clear();
                *self.trained.borrow_mut() = Some(t.clone());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// `shellflip train MJCF` alone.
    #[derive(Parser)]
    struct Bare {
        #[command(flatten)]
        args: Args,
    }

    #[test]
    fn the_flags_defaults_are_the_librarys() {
        let bare = Bare::parse_from(["train", "robot.xml"]).args;
        assert_eq!(bare.hyper.0, Hyper::default());
        assert_eq!(bare.schedule.0, Schedule::default());
        // Each flag's shown default reads back as the type's default.
        use crate::settings::Settings;
        let mut shown = (Hyper::default(), Schedule::default());
        for s in Hyper::settings() {
            shown.0.set(s.name, &s.default).unwrap();
        }
        for s in Schedule::settings() {
            shown.1.set(s.name, &s.default).unwrap();
        }
        assert_eq!(shown, (Hyper::default(), Schedule::default()));
        let set = Bare::parse_from([
            "train",
            "robot.xml",
            "--gamma",
            "0.9",
            "--eval-every",
            "7",
            "--actor-hidden",
            "8,9",
            "--twin-critics",
            "--task",
            "randomized",
        ]);
        assert_eq!(set.args.hyper.0.gamma, 0.9);
        assert_eq!(set.args.hyper.0.actor_hidden, [8, 9]);
        assert!(set.args.hyper.0.twin_critics);
        assert_eq!(set.args.schedule.0.eval_every, 7);
        assert_eq!(set.args.schedule.0.task, crate::env::Task::Randomized);
        assert!(Bare::try_parse_from(["train", "robot.xml", "--gamma", "x"]).is_err());
    }

    #[test]
    fn resume_flags_keep_the_run_or_extend_it() {
        let mut config = Config::new(
            std::path::Path::new("robot.xml"),
            "<mujoco/>",
            3,
            1,
            Hyper::default(),
            Schedule::default(),
            FINAL_EPISODES,
            0,
        );
        let given = |id: &str, v: serde_json::Value| vec![(id.to_string(), v)];
        let same = given("gamma", serde_json::json!(Hyper::default().gamma));
        apply_resume_flags(&mut config, &same).unwrap();
        let err = apply_resume_flags(&mut config, &given("eval_every", serde_json::json!(5)));
        assert!(err
            .unwrap_err()
            .to_string()
            .contains("--eval-every 5 contradicts"));
        let err = apply_resume_flags(&mut config, &given("steps", serde_json::json!(10)));
        assert!(err.unwrap_err().to_string().contains("not shortened"));
        apply_resume_flags(&mut config, &given("steps", serde_json::json!(300_000))).unwrap();
        assert_eq!(config.schedule.steps, 300_000);
        // The stopping rule, off and so absent from config.json: 0 agrees, 5 contradicts.
        apply_resume_flags(&mut config, &given("stop_when_done", serde_json::json!(0))).unwrap();
        let err = apply_resume_flags(&mut config, &given("stop_when_done", serde_json::json!(5)));
        assert!(err
            .unwrap_err()
            .to_string()
            .contains("--stop-when-done 5 contradicts"));
    }

    #[test]
    fn every_field_a_refusal_can_name_is_a_flag() {
        use clap::CommandFactory;
        let cmd = Bare::command();
        let longs: Vec<String> = cmd
            .get_arguments()
            .filter_map(|a| a.get_long())
            .map(|l| format!("--{l}"))
            .collect();
        let hyper = serde_json::to_value(Hyper::default()).unwrap();
        let schedule = serde_json::to_value(Schedule::default()).unwrap();
        let fields = hyper
            .as_object()
            .unwrap()
            .keys()
            .chain(schedule.as_object().unwrap().keys());
        for field in fields
            .map(String::as_str)
            .chain(["threads", "final_episodes"])
        {
            let flag = crate::cli::flags::flag(field);
            assert!(longs.contains(&flag), "{field}: no {flag} in {longs:?}");
        }
        // A refusal comes out naming the flags.
        let bad = Hyper {
            buffer_size: 10,
            ..Hyper::default()
        };
        let err = crate::cli::flags::in_flags(bad.validate().unwrap_err()).to_string();
        assert!(
            err.contains("--buffer-size must be at least --batch-size"),
            "{err}"
        );
    }
}
