//! The joints action mode with real MuJoCo, real libtorch and real files:
//! the eight-motor action and the longer observation (shapes, ranges, the
//! servo mapping), a scripted joint-space recovery, the 1-D mode left as it
//! was, a joints-mode checkpoint that round-trips, and a bad `--action`.

use shellflip::control::swing::{Swing, SwingGains};
use shellflip::control::tuning::Tuning;
use shellflip::ddpg::{Agent, Dims, Hyper, Policy, JOINT_FEAT_DIM};
use shellflip::env::{
    swing_in_joints, ActionMode, Env, EnvConfig, EnvError, Start, Task, JOINTS, PROPRIO_DIM,
};
use shellflip::rollout::run_episode;
use shellflip::train::{checkpoint_path, start, Options, Outcome, Schedule};
use std::ffi::OsStr;
use std::path::Path;
use std::sync::atomic::AtomicBool;

mod common;
use common::{load, shellflip, MJCF};

/// Runs the binary with `args`, asserts it succeeded, returns its stdout.
fn succeeds(args: &[&OsStr]) -> String {
    let (code, stdout, stderr) = shellflip(args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
    stdout
}

/// `s` as a binary's argument.
fn os(s: &str) -> &OsStr {
    OsStr::new(s)
}

fn joints(cfg: EnvConfig) -> EnvConfig {
    EnvConfig {
        action: ActionMode::Joints,
        ..cfg
    }
}

#[test]
fn the_joints_observation_has_its_shapes_and_ranges() {
    let (model, robot) = load();
    let mut env = Env::new(&model, &robot, joints(EnvConfig::default())).unwrap();
    env.reset(Start::Seed(3)).unwrap();
    let p = env.proprio();
    assert_eq!(p.to_array().len(), PROPRIO_DIM);
    // Lying inverted: gravity points along the body's +z (the dome is down).
    let g = p.gravity;
    let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    assert!((norm - 1.0).abs() < 1e-9, "{g:?}");
    assert!(g[2] > 0.99, "{g:?}");
    assert_eq!(p.last_action, [0.0; JOINTS]);
    let a = [0.3, -0.2, 0.1, 0.0, 0.5, -0.5, 1.0, -1.0];
    for _ in 0..25 {
        let step = env.step_joints(&a).unwrap();
        assert!(!step.truncated);
    }
    let p = env.proprio();
    assert_eq!(p.last_action, a);
    assert!(p.feet.iter().all(|&f| f == 0.0 || f == 1.0));
    // The hips' angles and the gyro are what the paper's state averages and reads.
    let obs = env.observation();
    let mean_hip = p.joint_pos[..4].iter().sum::<f64>() / 4.0;
    assert!((mean_hip - obs.theta).abs() < 1e-12);
    assert_eq!(p.gyro[0], obs.phi_dot);
    // The networks see 8 + 34 numbers, all finite.
    let f = shellflip::ddpg::joint_features(&obs, &p);
    assert_eq!(f.len(), JOINT_FEAT_DIM);
    assert!(f.iter().all(|v| v.is_finite()));
}

#[test]
fn an_action_of_the_wrong_size_or_mode_is_refused() {
    let (model, robot) = load();
    let mut swing = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    swing.reset(Start::Seed(0)).unwrap();
    let err = swing.step_joints(&[0.0; JOINTS]).unwrap_err();
    assert_eq!(
        err,
        EnvError::ActionSize {
            got: 8,
            expected: 1
        }
    );
    let mut env = Env::new(&model, &robot, joints(EnvConfig::default())).unwrap();
    env.reset(Start::Seed(0)).unwrap();
    assert!(matches!(
        env.step_joints(&[0.0; 3]),
        Err(EnvError::ActionSize {
            got: 3,
            expected: 8
        })
    ));
    let mut bad = [0.0; JOINTS];
    bad[5] = f64::NAN;
    assert!(matches!(
        env.step_joints(&bad),
        Err(EnvError::NonFiniteAction(_))
    ));
}

#[test]
fn targets_of_plus_and_minus_one_reach_the_joints_range_ends() {
    let (model, robot) = load();
    let mut env = Env::new(&model, &robot, joints(EnvConfig::default())).unwrap();
    // The hips' targets are the 1-D mode's range; the knees' their joint's.
    assert_eq!(
        robot.joint_targets[0],
        [-robot.hip_target_max, robot.hip_target_max]
    );
    assert_eq!(robot.joint_targets[4], [-0.2, 2.6]);
    for sign in [1.0, -1.0] {
        env.reset(Start::Seed(0)).unwrap();
        for _ in 0..75 {
            env.step_joints(&[sign; JOINTS]).unwrap();
        }
        let ctrl = env.data().ctrl();
        let q = env.proprio().joint_pos;
        for (k, (&act, range)) in robot
            .hip_act
            .iter()
            .chain(&robot.knee_act)
            .zip(robot.joint_targets)
            .enumerate()
        {
            let end = if sign > 0.0 { range[1] } else { range[0] };
            assert_eq!(ctrl[act], end, "motor {k} at {sign}");
            assert!(
                (q[k] - end).abs() < 0.15,
                "motor {k} at {sign}: joint at {} rad, its end {end}",
                q[k]
            );
        }
    }
}

#[test]
fn the_scripted_swing_in_joint_space_recovers_exactly_as_in_the_1d_mode() {
    let (model, robot) = load();
    let gains = SwingGains::tuned(&Tuning::measure(&model, &robot).unwrap());
    for task in [Task::Nominal, Task::Randomized] {
        let mut one = Env::new(&model, &robot, task.config()).unwrap();
        let mut eight = Env::new(&model, &robot, joints(task.config())).unwrap();
        for seed in [1, 2] {
            let a = run_episode(&mut one, &mut Swing::new(gains), 0, seed).unwrap();
            let b = run_episode(&mut eight, &mut Swing::new(gains), 0, seed).unwrap();
            assert!(b.recovered_since().is_some(), "{task:?} seed {seed}");
            assert_eq!(a.recovered_since(), b.recovered_since());
            assert_eq!(a.samples.len(), b.samples.len());
            for (x, y) in a.samples.iter().zip(&b.samples) {
                assert_eq!(x.obs, y.obs);
                assert_eq!(x.action, y.action);
                assert_eq!(y.joints, Some(swing_in_joints(x.action)));
                assert_eq!(x.joints, None);
            }
        }
    }
}

#[test]
fn the_1d_mode_config_and_checkpoint_header_carry_no_new_fields() {
    let json = serde_json::to_value(EnvConfig::default()).unwrap();
    assert!(json.get("action").is_none());
    let cfg: EnvConfig = serde_json::from_value(json).unwrap();
    assert_eq!(cfg.action, ActionMode::Swing);
    let j = serde_json::to_value(joints(EnvConfig::default())).unwrap();
    assert_eq!(j["action"], "joints");
}

#[test]
fn a_joints_mode_run_trains_and_its_checkpoint_round_trips() {
    let dir = std::env::temp_dir().join(format!("shellflip-joints-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let hyper = Hyper {
        actor_hidden: vec![32, 32],
        critic_hidden: vec![64, 64],
        batch_size: 64,
        warmup_steps: 500,
        ..Hyper::default()
    };
    let schedule = Schedule {
        steps: 1_500,
        eval_every: 1_000,
        eval_episodes: 1,
        reference_episodes: 2,
        action: ActionMode::Joints,
        ..Schedule::default()
    };
    let stop = AtomicBool::new(false);
    let opts = Options {
        stop: &stop,
        stop_after_steps: None,
        report: None,
        final_episodes: 1,
        live: None,
    };
    let outcome = start(Path::new(MJCF), &dir, 4, 1, hyper.clone(), schedule, &opts).unwrap();
    assert!(matches!(outcome, Outcome::Finished(_)));
    let (agent, _) = Agent::load(&checkpoint_path(&dir), &hyper).unwrap();
    assert_eq!(agent.dims, Dims::of(ActionMode::Joints));
    assert_eq!(agent.dims.actions, JOINTS);
    let policy = Policy::load(&checkpoint_path(&dir)).unwrap();
    assert_eq!(policy.dims(), agent.dims);
    // The loaded policy is the saved one: the same eight actions, bit for bit.
    let f: Vec<f32> = (0..JOINT_FEAT_DIM)
        .map(|i| (i as f32 * 0.37).sin())
        .collect();
    let (mut a, mut b) = ([0.0; JOINTS], [0.0; JOINTS]);
    policy.clone().act_into(&f, &mut a);
    let best = agent.best_policy().unwrap();
    best.clone().act_into(&f, &mut b);
    assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    assert!(
        a.iter().any(|&x| x != a[0]),
        "eight outputs, not one copied: {a:?}"
    );
    let config = std::fs::read_to_string(dir.join("config.json")).unwrap();
    assert!(config.contains("\"action\":\"joints\"") || config.contains("\"action\": \"joints\""));
    // It evaluates in the joints mode, and the 1-D mode refuses it in one line.
    let eval = |action: &'static str| {
        let mut args = vec![os("eval"), os(MJCF), os("--controller"), os("ddpg")];
        args.extend([os("--policy"), dir.as_os_str(), os("--episodes"), os("1")]);
        args.extend([
            os("--threads"),
            os("1"),
            os("--json"),
            os("--action"),
            os(action),
        ]);
        shellflip(&args)
    };
    let (code, _, err) = eval("joints");
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = eval("swing");
    assert_eq!(code, 2);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--action joints"), "{err}");
    // It exports: the .npz with the 42 feature names, the ONNX graph with 8 outputs.
    let npz = dir.with_extension("npz");
    let onnx = dir.with_extension("onnx");
    let onnx2 = dir.with_extension("2.onnx");
    for (flag, file) in [("--npz", &npz), ("--onnx", &onnx)] {
        succeeds(&[os("export"), dir.as_os_str(), os(flag), file.as_os_str()]);
    }
    let said = succeeds(&[
        os("export"),
        dir.as_os_str(),
        os("--onnx"),
        onnx2.as_os_str(),
    ]);
    assert!(
        said.contains(&format!("actor {JOINT_FEAT_DIM} → 32 → 32 → 8")),
        "{said}"
    );
    for f in [npz, onnx, onnx2] {
        let _ = std::fs::remove_file(f);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_action_mode_is_a_one_line_error() {
    for args in [
        vec!["eval", MJCF, "--action", "torque"],
        vec![
            "train",
            MJCF,
            "--action",
            "torque",
            "--out",
            "/nonexistent/x",
        ],
    ] {
        let args: Vec<&OsStr> = args.into_iter().map(os).collect();
        let (code, _, err) = shellflip(&args);
        assert_eq!(code, 2, "{args:?}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains("torque"), "{err}");
        assert!(err.contains("joints"), "{err}");
    }
}

#[test]
fn a_joints_mode_log_records_the_eight_targets_and_compares() {
    let dir = std::env::temp_dir().join(format!("shellflip-joints-log-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (one, eight) = (dir.join("swing.mcap"), dir.join("joints.mcap"));
    for (log, action) in [(&one, "swing"), (&eight, "joints")] {
        let mut args = vec![os("eval"), os(MJCF), os("--controller"), os("bangbang")];
        args.extend([os("--episodes"), os("2"), os("--threads"), os("1")]);
        args.extend([os("--action"), os(action), os("--log"), log.as_os_str()]);
        succeeds(&args);
    }
    let a = shellflip::log::reader::read_run(&one).unwrap();
    let b = shellflip::log::reader::read_run(&eight).unwrap();
    assert_eq!(a.traces.len(), 2);
    for (x, y) in a.traces.iter().zip(&b.traces) {
        assert_eq!(x.recovered_since(), y.recovered_since());
        for (s, t) in x.samples.iter().zip(&y.samples) {
            assert_eq!(s.joints, None);
            assert_eq!(t.joints, Some(swing_in_joints(s.action)));
            assert_eq!(s.action, t.action);
        }
    }
    // `compare` reads both: the same row, whichever mode drove the hips.
    let table = succeeds(&[os("compare"), one.as_os_str(), eight.as_os_str()]);
    let rate = table
        .lines()
        .find(|l| l.contains("action rate"))
        .unwrap_or_else(|| panic!("{table}"));
    let cells: Vec<&str> = rate.split_whitespace().rev().take(2).collect();
    assert!(cells[0].parse::<f64>().is_ok_and(|r| r > 0.0), "{rate}");
    assert_eq!(cells[0], cells[1], "{rate}");
    let _ = std::fs::remove_dir_all(&dir);
}
