//! The library reports to its caller: `eval::run` hands every trace to the
//! sink in episode order, training reports its progress as events, and the
//! controller registry builds every controller by name — with the real
//! model, MuJoCo and libtorch, and no command layer.

use shellflip::ddpg::Hyper;
use shellflip::env::{EnvConfig, Push, Task};
use shellflip::error::{Error, ErrorKind, Result};
use shellflip::eval::{Batch, EvalPlan};
use shellflip::registry::{factory, ControllerKind};
use shellflip::rollout::Trace;
use shellflip::train::{start, Event, Options, Outcome, Schedule};
use std::cell::RefCell;
use std::sync::atomic::AtomicBool;

mod common;
use common::{load, MJCF};

#[test]
fn eval_hands_every_trace_to_the_sink_in_episode_order() {
    let (model, robot) = load();
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg: EnvConfig::default(),
        threads: 2,
        record_poses: false,
    };
    let plan = EvalPlan {
        episodes: 3,
        seed: 5,
        push: Some(Push::standard()),
        tolerance: false,
    };
    let f = factory("swing", None, &model, &robot).unwrap();
    let eval = |sink: &mut dyn FnMut(&Trace) -> Result<()>| {
        shellflip::eval::run(&batch, "swing", Task::Nominal, &f, &plan, None, sink)
    };
    let mut seen = Vec::new();
    let done = eval(&mut |t| {
        seen.push((t.episode, t.seed));
        Ok(())
    })
    .unwrap();
    let returned: Vec<(usize, u64)> = done.traces.iter().map(|t| (t.episode, t.seed)).collect();
    assert_eq!(seen, returned);
    assert_eq!(
        seen.iter().map(|s| s.0).collect::<Vec<_>>(),
        [0, 1, 2, 3, 4, 5]
    );
    assert_eq!(done.row.task, "nominal");
    assert_eq!(done.row.episodes, 3);
    assert!(done.real_time_factor.is_some_and(|r| r > 0.0));
    // A refusing sink stops the batch with its error.
    let err = eval(&mut |_| Err(Error::new("disk full"))).unwrap_err();
    assert_eq!(err.to_string(), "disk full");
}

#[test]
fn training_reports_its_progress_in_order() {
    let dir = std::env::temp_dir().join(format!("shellflip-reporting-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let events = RefCell::new(Vec::new());
    let report = |e: Event<'_>| {
        events.borrow_mut().push(match e {
            Event::Started { env_steps, steps } => format!("started {env_steps} {steps}"),
            Event::Episode { env_steps, status } => {
                assert!(!status.is_empty());
                format!("episode {env_steps}")
            }
            Event::Validation(v) => format!("validation {}", v.env_steps),
            Event::Done { env_steps, .. } => format!("done {env_steps}"),
            Event::Restart { number, .. } => format!("restart {number}"),
            Event::Stopped => "stopped".into(),
            Event::Trained(t) => format!("trained {} {}", t.env_steps, t.final_episodes),
        })
    };
    let stop = AtomicBool::new(false);
    let opts = Options {
        stop: &stop,
        stop_after_steps: None,
        report: Some(&report),
        final_episodes: 2,
        live: None,
    };
    let hyper = Hyper {
        actor_hidden: vec![16],
        critic_hidden: vec![32],
        batch_size: 32,
        warmup_steps: 500,
        ..Hyper::default()
    };
    let schedule = Schedule {
        steps: 1_500,
        eval_every: 1_000,
        eval_episodes: 2,
        restart_after: 0,
        ..Schedule::default()
    };
    let outcome = start(MJCF.as_ref(), &dir, 1, 1, hyper, schedule, &opts).unwrap();
    assert!(matches!(outcome, Outcome::Finished(_)));
    let events = events.into_inner();
    assert_eq!(events[0], "started 0 1500");
    let last = events.last().unwrap();
    assert!(
        last.starts_with("trained ") && last.ends_with(" 2"),
        "{last}"
    );
    // Validations (every 1 000 steps, at the episode end past it), each
    // reported before the episode that ended there.
    let validations: Vec<usize> = (0..events.len())
        .filter(|&k| events[k].starts_with("validation "))
        .collect();
    assert!(!validations.is_empty(), "{events:?}");
    for k in validations {
        let at = events[k].strip_prefix("validation ").unwrap();
        assert_eq!(events[k + 1], format!("episode {at}"), "{events:?}");
    }
    assert!(!events.contains(&"stopped".to_string()));
    // Episodes report a growing step count.
    let steps: Vec<u64> = events
        .iter()
        .filter_map(|e| e.strip_prefix("episode ")?.parse().ok())
        .collect();
    assert!(steps.windows(2).all(|w| w[0] < w[1]), "{steps:?}");
    assert!(*steps.last().unwrap() >= 1_500);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_registry_builds_every_controller_by_name() {
    let (model, robot) = load();
    for kind in ControllerKind::ALL {
        let built = factory(kind.name(), None, &model, &robot);
        match kind {
            // A trained policy needs its run directory.
            ControllerKind::Ddpg => {
                let err = built.err().unwrap();
                assert_eq!(err.kind(), ErrorKind::Invalid);
                assert_eq!(err.settings(), ["controller", "policy"]);
            }
            _ => {
                let ctrl = (built.unwrap())().unwrap();
                assert!(!ctrl.name().is_empty(), "{kind:?}");
            }
        }
    }
    let err = factory("pid", Some(MJCF.as_ref()), &model, &robot)
        .err()
        .unwrap();
    assert_eq!(err.settings(), ["policy", "controller"]);
    assert!(factory("pd", None, &model, &robot).is_err());
}

#[test]
fn train_help_shows_every_setting_with_its_doc_and_default() {
    use shellflip::settings::Settings;
    let (code, help, _) = common::shellflip(&["train".as_ref(), "--help".as_ref()]);
    assert_eq!(code, 0);
    for s in Hyper::settings().into_iter().chain(Schedule::settings()) {
        let flag = format!("--{}", s.name.replace('_', "-"));
        let line = help
            .lines()
            .position(|l| l.trim_start().starts_with(&format!("{flag} ")))
            .unwrap_or_else(|| panic!("no {flag} in train --help"));
        // The doc's first words, then the default, on the line after the flag.
        let text = help.lines().nth(line + 1).unwrap();
        let first: Vec<&str> = s.doc.split_whitespace().take(2).collect();
        assert!(text.contains(&first.join(" ")), "{flag}: {text}");
        assert!(
            text.contains(&format!("[default: {}]", s.default)),
            "{flag}: {text}"
        );
    }
}
