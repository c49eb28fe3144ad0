//! The classical baselines on the real model: they recover, with and without the
//! push, LQR's gain stabilizes its linearization, and `eval` behaves.

use shellflip::control::lqr::{linearize_rocking, Lqr, LqrGains};
use shellflip::control::tuning::REFERENCE;
use shellflip::env::{EnvConfig, Push};
use shellflip::eval::{evaluate, Batch, EvalPlan};
use shellflip::registry::factory;

mod common;
use common::{load, shellflip, MJCF};

#[test]
fn every_classical_controller_recovers_with_and_without_the_push() {
    let (model, robot) = load();
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg: EnvConfig::default(),
        threads: 2,
        record_poses: false,
    };
    let plan = EvalPlan {
        episodes: 20,
        seed: 0,
        push: Some(Push::standard()),
        tolerance: false,
    };
    for name in ["pid", "lqr", "energy"] {
        let f = factory(name, None, &model, &robot).unwrap();
        let (row, traces) = evaluate(&batch, name, f.as_ref(), &plan).unwrap();
        assert_eq!(traces.len(), 40);
        assert!(row.success_rate >= 0.9, "{name}: {row:?}");
        assert!(
            row.push_success_rate.unwrap() >= 0.9,
            "{name} pushed: {row:?}"
        );
        assert!(row.push_adjustment_time_s.is_some(), "{name}");
        let t = row.adjustment_time_s.unwrap();
        assert!(t.median > 0.0 && t.p90 < 20.0, "{name}: {t:?}");
        assert_eq!(row.unstable_episodes, 0, "{name}");
    }
}

#[test]
fn lqr_gain_stabilizes_the_linearized_rocking() {
    let (model, robot) = load();
    let rocking = linearize_rocking(&model, &robot, 10).unwrap();
    // With the legs residualized the rocking sits at the edge of stability.
    let open = rocking
        .a
        .complex_eigenvalues()
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max);
    assert!(open > 0.95, "open-loop spectral radius {open}");
    let lqr = Lqr::new(LqrGains::tuned(&REFERENCE), &rocking).unwrap();
    let closed = rocking.a - rocking.b * lqr.k();
    let rho = closed
        .complex_eigenvalues()
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max);
    assert!(rho < 1.0, "closed-loop spectral radius {rho}");
    assert!(rho < open, "feedback damps the rocking: {rho} vs {open}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (model, robot) = load();
    let f = factory("energy", None, &model, &robot).unwrap();
    let run = |threads| {
        let batch = Batch {
            model: &model,
            robot: &robot,
            cfg: EnvConfig::default(),
            threads,
            record_poses: false,
        };
        batch.run(f.as_ref(), 7, 6, 0).unwrap()
    };
    assert_eq!(run(1), run(2));
}

fn eval(args: &[&str]) -> (i32, String, String) {
    let mut all: Vec<&std::ffi::OsStr> = vec!["eval".as_ref(), MJCF.as_ref()];
    all.extend(args.iter().map(std::ffi::OsStr::new));
    shellflip(&all)
}

#[test]
fn eval_json_has_every_spec_key() {
    let (code, stdout, stderr) = eval(&[
        "--controller",
        "lqr",
        "--episodes",
        "3",
        "--push",
        "10@1.0",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    for key in [
        "controller",
        "episodes",
        "success_rate",
        "unstable_episodes",
        "adjustment_time_s",
        "swing_periods",
        "push_adjustment_time_s",
        "push_tolerance_n",
        "push_tolerance_rel",
    ] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert_eq!(v["controller"], "lqr");
    assert_eq!(v["episodes"], 3);
    for key in [
        "adjustment_time_s",
        "swing_periods",
        "push_adjustment_time_s",
    ] {
        let s = &v[key];
        assert!(
            s["median"].is_number() && s["mean"].is_number() && s["p90"].is_number(),
            "{key}: {s}"
        );
    }
    assert!(
        v["push_tolerance_n"].is_null(),
        "not searched without --tolerance"
    );
}

#[test]
fn eval_refuses_bad_arguments_in_one_line() {
    for (args, needle) in [
        (
            vec!["--controller", "bogus"],
            "invalid value 'bogus' for '--controller",
        ),
        (vec!["--controller", "pid", "--push", "ten"], "--push"),
        (vec!["--controller", "pid", "--push", "10@soon"], "--push"),
        (
            vec!["--controller", "pid", "--episodes", "0"],
            "--episodes must be at least 1",
        ),
        (vec!["--controller", "ddpg"], "--policy"),
    ] {
        let (code, stdout, stderr) = eval(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stdout.is_empty(), "{args:?}");
        let first = stderr.lines().next().unwrap_or("");
        assert!(
            first.starts_with("error: ") && stderr.contains(needle),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{args:?}");
    }
}
