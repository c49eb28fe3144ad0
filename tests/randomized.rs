//! The randomized task on the real model: every draw stays in its range, the
//! same seed gives the same episode, nothing of an episode's body or ground
//! leaks into the next episode or another thread, and a slope made by tilting
//! gravity moves the robot as a tilted floor does.

use shellflip::control::swing::{Swing, SwingGains};
use shellflip::control::tuning::REFERENCE;
use shellflip::env::{Env, EnvConfig, Episode, Randomization, Start, Task};
use shellflip::eval::{episode_seed, Batch};
use shellflip::registry::factory;
use shellflip::robot::rotate;
use shellflip::rollout::run_episode;
use shellflip::sim::{Data, Model};

mod common;
use common::{load, MJCF};

fn within(v: f64, [lo, hi]: [f64; 2], what: &str) {
    assert!(v >= lo && v <= hi, "{what} = {v} outside [{lo}, {hi}]");
}

#[test]
fn draws_respect_every_range_and_reach_across_it() {
    let r = Randomization::default();
    let n = 2000;
    let draws: Vec<Episode> = (0..n)
        .map(|i| Episode::draw(&r, episode_seed(3, i)))
        .collect();
    for e in &draws {
        if e.on_side {
            let off = e.roll - e.roll.signum() * std::f64::consts::FRAC_PI_2;
            within(off, r.side_roll_offset, "side roll offset");
        } else {
            within(e.roll, r.roll, "roll");
        }
        within(e.roll_rate, r.roll_rate, "roll rate");
        e.hips.iter().for_each(|&h| within(h, r.hip, "hip"));
        e.knees.iter().for_each(|&k| within(k, r.knee, "knee"));
        within(e.drop_height_m, r.drop_height_m, "drop");
        within(e.shell_mass_scale, r.shell_mass_scale, "mass");
        e.com_offset_m
            .iter()
            .for_each(|&c| within(c, r.com_offset_m, "com"));
        within(e.hip_torque_cap_scale, r.hip_torque_cap_scale, "torque cap");
        within(e.servo_gain_scale, r.servo_gain_scale, "gain");
        within(e.joint_damping_scale, r.joint_damping_scale, "damping");
        within(e.friction, r.friction, "friction");
        within(e.slope.to_degrees(), r.slope_deg, "slope");
        within(e.slope_azimuth.to_degrees(), r.slope_azimuth_deg, "azimuth");
    }
    // Not degenerate: the draws spread over their ranges and the coins land both ways.
    let span = |f: &dyn Fn(&Episode) -> f64| {
        let v: Vec<f64> = draws.iter().map(f).collect();
        (
            v.iter().cloned().fold(f64::MAX, f64::min),
            v.iter().cloned().fold(f64::MIN, f64::max),
        )
    };
    let (lo, hi) = span(&|e| e.friction);
    assert!(lo < 0.32 && hi > 1.18, "friction spans {lo}..{hi}");
    let (lo, hi) = span(&|e| e.slope.to_degrees());
    assert!(lo < 0.1 && hi > 9.9, "slope spans {lo}..{hi}");
    let side = draws.iter().filter(|e| e.on_side).count() as f64 / n as f64;
    assert!(
        (side - r.side_probability).abs() < 0.03,
        "side share {side}"
    );
    let late = draws.iter().filter(|e| e.latency).count() as f64 / n as f64;
    assert!(
        (late - r.latency_probability).abs() < 0.03,
        "late share {late}"
    );
    assert!(draws.iter().any(|e| e.on_side && e.roll > 0.0));
    assert!(draws.iter().any(|e| e.on_side && e.roll < 0.0));
}

#[test]
fn each_episode_steps_with_its_own_draw_and_the_shared_model_is_untouched() {
    let (model, robot) = load();
    let r = Randomization::default();
    let mut env = Env::new(&model, &robot, Task::Randomized.config()).unwrap();
    let nominal_mass = model.body_mass()[robot.shell];
    let nominal_ipos: Vec<f64> = model.body_ipos()[3 * robot.shell..3 * robot.shell + 3].to_vec();
    let nominal_damping = model.dof_damping()[robot.hip_dof[0]];
    let nominal_gain = model.actuator_gainprm(robot.hip_act[0])[0];
    let nominal_cap = model.actuator_forcerange(robot.hip_act[0])[1];
    for i in 0..40 {
        let seed = episode_seed(11, i);
        env.reset(Start::Seed(seed)).unwrap();
        let e = *env.episode().unwrap();
        assert_eq!(e, Episode::draw(&r, seed));
        let m = env.data().physics_model();
        assert!(!std::ptr::eq(m, &model), "a private copy steps");
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        assert!(close(
            m.body_mass()[robot.shell],
            nominal_mass * e.shell_mass_scale
        ));
        let ipos = &m.body_ipos()[3 * robot.shell..3 * robot.shell + 3];
        for ((got, base), d) in ipos.iter().zip(&nominal_ipos).zip(e.com_offset_m) {
            assert!(close(*got, base + d));
        }
        assert!(close(
            m.dof_damping()[robot.hip_dof[0]],
            nominal_damping * e.joint_damping_scale
        ));
        assert!(close(
            m.actuator_gainprm(robot.hip_act[0])[0],
            nominal_gain * e.servo_gain_scale
        ));
        assert!(close(
            m.actuator_forcerange(robot.hip_act[0])[1],
            nominal_cap * e.hip_torque_cap_scale
        ));
        for g in 0..m.ngeom() {
            assert_eq!(m.geom_friction()[3 * g], e.friction);
        }
        let g = m.gravity();
        let tilt = (-g[2] / g.iter().map(|v| v * v).sum::<f64>().sqrt()).acos();
        assert!((tilt - e.slope).abs() < 1e-9);
        assert!(tilt.to_degrees() <= r.slope_deg[1] + 1e-9);
        // The episode starts settled at t = 0, and the draw's start.
        assert_eq!(env.data().time(), 0.0);
        assert!(env.data().is_finite());
    }
    // The shared model is as loaded.
    let fresh = Model::from_xml_file(MJCF).unwrap();
    assert_eq!(model.body_mass(), fresh.body_mass());
    assert_eq!(model.body_ipos(), fresh.body_ipos());
    assert_eq!(model.geom_friction(), fresh.geom_friction());
    assert_eq!(model.dof_damping(), fresh.dof_damping());
    assert_eq!(model.gravity(), fresh.gravity());
    assert_eq!(
        model.actuator_gainprm(robot.hip_act[0]),
        fresh.actuator_gainprm(robot.hip_act[0])
    );
}

#[test]
fn the_same_seed_gives_the_same_episode_and_another_seed_another() {
    let (model, robot) = load();
    let cfg = Task::Randomized.config();
    let episode = |env: &mut Env<'_>, seed| {
        let mut ctrl = Swing::new(SwingGains::tuned(&REFERENCE));
        run_episode(env, &mut ctrl, 0, seed).unwrap()
    };
    let mut a = Env::new(&model, &robot, cfg).unwrap();
    let mut b = Env::new(&model, &robot, cfg).unwrap();
    let s = episode_seed(5, 0);
    let first = episode(&mut a, s);
    // b runs other episodes first: the seed alone decides.
    episode(&mut b, episode_seed(5, 1));
    episode(&mut b, episode_seed(5, 2));
    assert_eq!(episode(&mut b, s), first);
    assert_eq!(episode(&mut a, s), first, "the same env, again");
    assert_ne!(episode(&mut a, episode_seed(5, 1)), first);
    assert!(first
        .samples
        .iter()
        .all(|x| x.actuator_energy_j.is_finite()));
}

#[test]
fn a_nominal_episode_after_randomized_ones_equals_a_fresh_one() {
    let (model, robot) = load();
    let mut ctrl = Swing::new(SwingGains::tuned(&REFERENCE));
    let nominal = |env: &mut Env<'_>, ctrl: &mut Swing| {
        // The nominal task's start, through a reset that takes the nominal model.
        use shellflip::control::Controller;
        ctrl.reset();
        let mut obs = env
            .reset(Start::Pose {
                roll: 0.03,
                roll_rate: -0.02,
                legs: [0.01, -0.02, 0.0, 0.02],
            })
            .unwrap();
        let mut states = Vec::new();
        for _ in 0..300 {
            let a = ctrl.act(&obs, env.dt());
            let s = env.step(a).unwrap();
            states.push((
                env.data().qpos().to_vec(),
                env.data().qvel().to_vec(),
                s.obs,
            ));
            obs = s.obs;
            if s.terminated || s.truncated {
                break;
            }
        }
        states
    };
    let mut fresh = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let want = nominal(&mut fresh, &mut ctrl);
    let mut used = Env::new(&model, &robot, Task::Randomized.config()).unwrap();
    for i in 0..3 {
        run_episode(&mut used, &mut ctrl, i, episode_seed(9, i)).unwrap();
    }
    assert!(used.episode().is_some());
    assert_eq!(nominal(&mut used, &mut ctrl), want);
    assert!(used.episode().is_none());
    // And the nominal task's own reset equals a fresh environment's after randomized episodes.
    let mut ctrl2 = Swing::new(SwingGains::tuned(&REFERENCE));
    let mut fresh = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let want = run_episode(&mut fresh, &mut ctrl2, 0, 77).unwrap();
    let mut nominal_env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    run_episode(&mut nominal_env, &mut ctrl2, 0, 1).unwrap();
    assert_eq!(
        run_episode(&mut nominal_env, &mut ctrl2, 0, 77).unwrap(),
        want
    );
}

#[test]
fn randomized_batches_do_not_depend_on_the_thread_count() {
    let (model, robot) = load();
    let f = factory("bangbang", None, &model, &robot).unwrap();
    let run = |threads| {
        Batch {
            model: &model,
            robot: &robot,
            cfg: Task::Randomized.config(),
            threads,
            record_poses: false,
        }
        .run(f.as_ref(), 21, 6, 0)
        .unwrap()
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

/// Quaternion product a ⊗ b (w, x, y, z).
fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

#[test]
fn a_slope_through_gravity_moves_the_robot_as_a_tilted_floor_does() {
    let (flat, robot) = load();
    let slope_deg = 8.0;
    // The randomized task's own gravity for a slope downhill along +y.
    let r = Randomization {
        slope_deg: [slope_deg; 2],
        slope_azimuth_deg: [90.0; 2],
        ..Randomization::default()
    };
    let ep = Episode::draw(&r, 1);
    let g = ep.gravity(flat.gravity());
    // The same slope as geometry: the floor turned about x so that it falls towards +y.
    let s = slope_deg.to_radians();
    let xml = std::fs::read_to_string(MJCF).unwrap().replace(
        r#"<geom name="floor" type="plane""#,
        &format!(r#"<geom name="floor" type="plane" euler="{} 0 0""#, -s),
    );
    assert_ne!(xml, std::fs::read_to_string(MJCF).unwrap());
    let tilted = Model::from_xml_str(&xml).unwrap();
    // Floor frame → world of the tilted model.
    let q_floor = [(-s / 2.0).cos(), (-s / 2.0).sin(), 0.0, 0.0];

    let run = |gravity: Option<[f64; 3]>| -> f64 {
        let mut a = Data::new(&flat).unwrap();
        if let Some(g) = gravity {
            a.use_changed_model(|m| m.set_gravity(g)).unwrap();
        }
        let mut b = Data::new(&tilted).unwrap();
        a.reset_keyframe(robot.key_inverted).unwrap();
        b.reset_keyframe(robot.key_inverted).unwrap();
        {
            let (qa, qb) = (a.qpos().to_vec(), b.qpos_mut());
            let p = rotate(q_floor, [qa[0], qa[1], qa[2]]);
            qb[..3].copy_from_slice(&p);
            qb[3..7].copy_from_slice(&qmul(q_floor, [qa[3], qa[4], qa[5], qa[6]]));
        }
        let mut worst: f64 = 0.0;
        for step in 0..300 {
            // Swing the legs to rock it, as a controller would.
            let target = if (step / 60) % 2 == 0 { 1.2 } else { -1.2 };
            for d in [&mut a, &mut b] {
                let ctrl = d.ctrl_mut();
                for &i in &robot.hip_act {
                    ctrl[i] = target;
                }
            }
            a.step().unwrap();
            b.step().unwrap();
            let (qa, qb) = (a.qpos(), b.qpos());
            let p = rotate(q_floor, [qa[0], qa[1], qa[2]]);
            for k in 0..3 {
                worst = worst.max((p[k] - qb[k]).abs());
            }
            for &h in &robot.hip_qpos {
                worst = worst.max((qa[h] - qb[h]).abs());
            }
        }
        worst
    };
    let sloped = run(Some(g));
    let level = run(None);
    eprintln!("largest difference: tilted gravity {sloped:.2e}, level gravity {level:.2e}");
    assert!(sloped < 1e-9, "tilted gravity vs tilted floor: {sloped}");
    assert!(
        level > 10.0 * sloped.max(1e-4),
        "the test would notice a missing slope: {level} vs {sloped}"
    );
}

#[test]
fn eval_and_compare_report_the_task_and_the_effort_rows() {
    let dir = std::env::temp_dir().join(format!("shellflip-randomized-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("bangbang.mcap");
    let os = |s: &str| std::ffi::OsString::from(s);
    let (code, out, err) = common::shellflip(&[
        &os("eval"),
        &os(MJCF),
        &os("--controller"),
        &os("bangbang"),
        &os("--task"),
        &os("randomized"),
        &os("--episodes"),
        &os("4"),
        &os("--json"),
        &os("--log"),
        log.as_os_str(),
    ]);
    assert_eq!(code, 0, "{err}");
    let row: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(row["task"], "randomized");
    for key in [
        "actuator_energy_j",
        "peak_hip_torque_nm",
        "action_rate_per_s",
    ] {
        let median = row[key]["median"].as_f64().unwrap();
        assert!(median > 0.0, "{key}: {median}");
    }
    // The torque cap is drawn within ±20 % of 18 N·m.
    assert!(row["peak_hip_torque_nm"]["p90"].as_f64().unwrap() <= 18.0 * 1.2 + 1e-9);
    let (code, out, err) = common::shellflip(&[&os("compare"), log.as_os_str(), &os("--json")]);
    assert_eq!(code, 0, "{err}");
    let rows: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        rows["runs"][0], row,
        "compare recomputes eval's row from the log"
    );
    let (code, _, err) = common::shellflip(&[
        &os("eval"),
        &os(MJCF),
        &os("--controller"),
        &os("pid"),
        &os("--task"),
        &os("sideways"),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.starts_with("error:") && err.trim().lines().count() == 1,
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_action_rate_penalty_charges_every_change_of_action() {
    let (model, robot) = load();
    let mut plain = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let mut cfg = EnvConfig::default();
    cfg.reward.action_rate = 0.5;
    let mut charged = Env::new(&model, &robot, cfg).unwrap();
    plain.reset(Start::Seed(4)).unwrap();
    charged.reset(Start::Seed(4)).unwrap();
    let mut last = 0.0;
    for k in 0..40 {
        let a: f64 = if (k / 3) % 2 == 0 { 0.9 } else { -0.4 };
        let (p, c) = (plain.step(a).unwrap(), charged.step(a).unwrap());
        assert_eq!(p.obs, c.obs, "the penalty changes only the reward");
        let want = p.reward - 0.5 * (a - last).abs();
        assert!(
            (c.reward - want).abs() < 1e-12,
            "step {k}: {} vs {want}",
            c.reward
        );
        last = a;
    }
}

#[test]
fn a_snapshot_start_on_the_randomized_task_draws_its_body_and_ground_from_the_seed() {
    let (model, robot) = load();
    let mut nominal = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    nominal.reset(Start::Seed(2)).unwrap();
    for _ in 0..30 {
        nominal.step(0.7).unwrap();
    }
    let snap = nominal.snapshot();
    let mut env = Env::new(&model, &robot, Task::Randomized.config()).unwrap();
    env.reset(Start::Snapshot {
        snapshot: &snap,
        world: Some(99),
    })
    .unwrap();
    assert_eq!(
        env.episode(),
        Some(&Episode::draw(&Randomization::default(), 99))
    );
    // The start is the snapshot's (up to the quaternion's renormalization).
    for (a, b) in env.data().qpos().iter().zip(&snap.qpos) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
    let friction = env.data().physics_model().geom_friction()[0];
    assert_eq!(friction, env.episode().unwrap().friction);
    // On the nominal task it is the plain snapshot start.
    nominal
        .reset(Start::Snapshot {
            snapshot: &snap,
            world: Some(99),
        })
        .unwrap();
    assert!(nominal.episode().is_none());
    assert!(std::ptr::eq(nominal.data().physics_model(), &model));
}

#[test]
fn a_run_trained_on_the_randomized_task_labels_its_results_so() {
    let dir = std::env::temp_dir().join(format!("shellflip-rand-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let os = |s: &str| std::ffi::OsString::from(s);
    let (code, _, err) = common::shellflip(&[
        &os("train"),
        &os(MJCF),
        &os("--out"),
        dir.as_os_str(),
        &os("--task"),
        &os("randomized"),
        &os("--steps"),
        &os("300"),
        &os("--warmup-steps"),
        &os("1000"),
        &os("--eval-every"),
        &os("300"),
        &os("--eval-episodes"),
        &os("1"),
        &os("--final-episodes"),
        &os("2"),
        &os("--threads"),
        &os("1"),
    ]);
    assert_eq!(code, 0, "{err}");
    let row: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("eval.json")).unwrap()).unwrap();
    assert_eq!(row["task"], "randomized");
    let _ = std::fs::remove_dir_all(&dir);
}
