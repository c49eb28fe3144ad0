//! The floor and the strongest classical baselines: the MPC oracle, the
//! offline time-optimal search, `bangbang`, and the worst-case push search.

use shellflip::control::mpc::{stage_cost, Mpc, MpcConfig};
use shellflip::control::Controller;
use shellflip::env::{Env, EnvConfig, Observation, Start};
use shellflip::eval::{worst_case, Batch, WorstSearch};
use shellflip::metrics::table2;
use shellflip::optimum::{evaluate, scripted, search, Cem};
use shellflip::registry::factory;
use shellflip::rng::Rng;

mod common;
use common::{load, shellflip, MJCF};

/// Uniformly random actions, seeded: the baseline the planner must beat.
struct Random(Rng);

impl Controller for Random {
    fn name(&self) -> &'static str {
        "random"
    }
    fn reset(&mut self) {}
    fn act(&mut self, _obs: &Observation, _dt: f64) -> f64 {
        self.0.range(-1.0, 1.0)
    }
}

/// Runs `ctrl` from the nominal start for `seconds`; returns the summed stage
/// cost (the planner's own objective) and the largest |φ| reached.
fn short_run(env: &mut Env<'_>, ctrl: &mut dyn Controller, seconds: f64) -> (f64, f64) {
    ctrl.reset();
    let mut obs = env
        .reset(Start::Pose {
            roll: 0.0,
            roll_rate: 0.0,
            legs: [0.0; 4],
        })
        .unwrap();
    let (mut cost, mut max_phi) = (0.0, 0.0f64);
    while env.data().time() < seconds - 1e-9 {
        let a = ctrl.act_in(env, &obs, env.dt());
        let step = env.step(a).unwrap();
        assert!(!step.info.unstable);
        obs = step.obs;
        cost += stage_cost(&obs) * env.dt();
        max_phi = max_phi.max(obs.phi.abs());
    }
    (cost, max_phi)
}

#[test]
fn mpc_beats_a_random_controller_on_a_short_horizon() {
    let (model, robot) = load();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let cfg = MpcConfig {
        samples: 16,
        horizon_s: 1.0,
        replan_every: 5,
        ..MpcConfig::default()
    };
    let mut mpc = Mpc::new(cfg, &model, &robot, EnvConfig::default()).unwrap();
    let (mpc_cost, mpc_phi) = short_run(&mut env, &mut mpc, 2.0);
    for seed in 0..3 {
        let mut random = Random(Rng::new(seed));
        let (cost, phi) = short_run(&mut env, &mut random, 2.0);
        assert!(
            mpc_cost < cost,
            "seed {seed}: MPC cost {mpc_cost} vs random {cost}"
        );
        assert!(
            mpc_phi > phi,
            "seed {seed}: MPC |φ| {mpc_phi} vs random {phi}"
        );
    }
}

#[test]
fn mpc_plans_do_not_depend_on_its_thread_count() {
    let (model, robot) = load();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let mut actions = |threads| {
        let cfg = MpcConfig {
            samples: 6,
            horizon_s: 0.3,
            replan_every: 3,
            threads,
            seed: 5,
            ..MpcConfig::default()
        };
        let mut mpc = Mpc::new(cfg, &model, &robot, EnvConfig::default()).unwrap();
        let mut obs = env.reset(Start::Seed(11)).unwrap();
        let mut out = Vec::new();
        for _ in 0..15 {
            let a = mpc.act_in(&env, &obs, env.dt());
            out.push(a);
            obs = env.step(a).unwrap().obs;
        }
        out
    };
    let one = actions(1);
    assert!(one.iter().any(|a| a.abs() > 0.1), "it acts: {one:?}");
    assert_eq!(one, actions(3));
}

#[test]
fn offline_search_finds_the_scripted_time_or_better() {
    let (model, robot) = load();
    let (plan, scripted_s) = scripted(&model, &robot).unwrap();
    assert!(
        (4.5..6.0).contains(&scripted_s),
        "scripted bangbang at {scripted_s} s"
    );
    assert!(plan.segments_s.len() >= 3, "pumping then a kick: {plan:?}");
    // The open-loop replay of the scripted law's actions is the scripted run.
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let replay = evaluate(&mut env, &plan, 2.0 * scripted_s).unwrap();
    assert!(
        (replay - scripted_s).abs() < 1e-9,
        "{replay} vs {scripted_s}"
    );
    let cem = Cem {
        population: 6,
        iterations: 2,
        sigma_s: 0.2,
        seed: 1,
        threads: 2,
    };
    let best = search(&model, &robot, &plan, &cem, 2.0 * scripted_s).unwrap();
    assert!(best.time_s <= scripted_s, "{} > {scripted_s}", best.time_s);
    assert_eq!(best.history.len(), 2);
    assert!(best.history.windows(2).all(|w| w[1] <= w[0]));
    // The reported time is the reported sequence's.
    let again = evaluate(&mut env, &best.plan, 2.0 * scripted_s).unwrap();
    assert_eq!(again, best.time_s);
}

#[test]
fn worst_case_search_finds_a_planted_weak_time() {
    // A synthetic controller: survives 300 N anywhere, except a push along −y
    // at 1.75 s (the planted weak time), which it survives only up to 120 N.
    let times: Vec<f64> = (0..16).map(|k| k as f64 * 0.25).collect();
    let mut calls = 0;
    let search = WorstSearch::default();
    let w = worst_case(&times, &search, |force, t| {
        calls += 1;
        let limit = if (t - 1.75).abs() < 1e-9 && force < 0.0 {
            120.0
        } else {
            300.0
        };
        Ok(force.abs() <= limit)
    })
    .unwrap();
    assert_eq!(w.force_n, 120.0);
    assert_eq!(w.time_s, 1.75);
    assert_eq!(w.direction, -1.0);
    assert_eq!(w.curve.len(), times.len());
    for p in &w.curve {
        assert_eq!(p.positive_n, 300.0, "{p:?}");
        let expect = if p.t_s == 1.75 { 120.0 } else { 300.0 };
        assert_eq!(p.negative_n, expect, "{p:?}");
    }
    assert!(
        calls < times.len() * 2 * 10,
        "bisection, not a scan: {calls}"
    );
}

#[test]
fn bangbang_recovers_faster_than_the_other_classical_laws() {
    let (model, robot) = load();
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg: EnvConfig::default(),
        threads: 2,
        record_poses: false,
    };
    let f = factory("bangbang", None, &model, &robot).unwrap();
    let traces = batch.run(f.as_ref(), 0, 10, 0).unwrap();
    let row = table2("bangbang", &traces, None);
    assert_eq!(row.success_rate, 1.0, "{row:?}");
    let median = row.adjustment_time_s.unwrap().median;
    // PID, LQR and energy need about 10.4–11.7 s (docs/controllers.md).
    assert!(median < 6.0, "bangbang median {median} s");
    assert_eq!(row.swing_periods.unwrap().median, 1.0);
}

fn eval(args: &[&str]) -> (i32, String, String) {
    let mut all: Vec<&std::ffi::OsStr> = vec!["eval".as_ref(), MJCF.as_ref()];
    all.extend(args.iter().map(std::ffi::OsStr::new));
    shellflip(&all)
}

#[test]
fn eval_worst_tolerance_reports_a_curve_and_compare_reads_it_from_the_log() {
    // Coarse on purpose (two push times, 250 N steps): the search itself is
    // tested on the planted case above; this checks the command end to end,
    // and that the log carries the result to `compare` exactly.
    let dir = std::env::temp_dir().join(format!("shellflip-floor-worst-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("bangbang.mcap");
    let (code, stdout, stderr) = eval(&[
        "--controller",
        "bangbang",
        "--episodes",
        "2",
        "--tolerance",
        "worst",
        "--tolerance-step",
        "3",
        "--tolerance-resolution",
        "250",
        "--json",
        "--log",
        log.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let w = &v["worst_tolerance"];
    let curve = w["curve"].as_array().unwrap();
    assert_eq!(curve.len(), 2, "pushes at 0 and 3 s: {w}");
    let least = curve
        .iter()
        .flat_map(|p| {
            [
                p["positive_n"].as_f64().unwrap(),
                p["negative_n"].as_f64().unwrap(),
            ]
        })
        .fold(f64::INFINITY, f64::min);
    assert_eq!(w["force_n"].as_f64().unwrap(), least);
    assert!(least < 1000.0, "some push at some time fails: {w}");
    assert_eq!(
        w["search"],
        serde_json::json!({"step_s": 3.0, "resolution_n": 250.0, "max_n": 1000.0})
    );
    assert!(
        v["push_tolerance_n"].is_null(),
        "the paper's search did not run"
    );

    // `compare` on the log alone prints the same row, worst case included.
    let (code, replayed, stderr) =
        shellflip(&["compare".as_ref(), log.as_os_str(), "--json".as_ref()]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(replayed.trim(), format!("{{\"runs\":[{}]}}", stdout.trim()));
    let (code, table, stderr) = shellflip(&["compare".as_ref(), log.as_os_str()]);
    assert_eq!(code, 0, "{stderr}");
    let sign = if w["direction"].as_f64().unwrap() > 0.0 {
        "+"
    } else {
        "−"
    };
    for cell in [
        format!("{least:.1}"),
        format!("{:.2} {sign}y", w["time_s"].as_f64().unwrap()),
        "3 / 250".to_string(),
    ] {
        assert!(table.contains(&cell), "{cell} missing from:\n{table}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn eval_refuses_bad_planner_and_search_settings() {
    for (args, needle) in [
        (
            vec!["--controller", "mpc", "--mpc-samples", "1"],
            "--mpc-samples",
        ),
        (
            vec!["--controller", "mpc", "--mpc-horizon", "0"],
            "--mpc-horizon",
        ),
        (
            vec!["--controller", "mpc", "--mpc-knots", "1"],
            "--mpc-knots",
        ),
        (
            vec!["--controller", "pid", "--tolerance", "sometimes"],
            "--tolerance",
        ),
        (
            vec!["--controller", "pid", "--tolerance-step", "0"],
            "--tolerance-step",
        ),
    ] {
        let (code, stdout, stderr) = eval(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stdout.is_empty(), "{args:?}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(needle),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{args:?}");
    }
}
