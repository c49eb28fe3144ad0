//! The robot, the simulator wrapper and the environment, with headless MuJoCo:
//! the properties docs/task.md requires of the model, and the environment's contract.

use shellflip::control::finisher::FinisherGains;
use shellflip::control::swing::{Swing, SwingGains};
use shellflip::control::tuning::{measure_period, REFERENCE};
use shellflip::control::Controller;
use shellflip::env::{Env, EnvConfig, EnvError, Observation, Start};
use shellflip::error::{Error, ErrorKind};
use shellflip::metrics::swing_periods;
use shellflip::robot::Robot;
use shellflip::rollout::run_episode;
use shellflip::sim::{transition_fd, Data, Model, SimError};

mod common;
use common::{load, shellflip, MJCF};

/// Runs `policy(t)` open loop from the default inverted start for `seconds`;
/// returns the largest |φ| seen and whether the episode ended recovered.
fn open_loop(
    model: &Model,
    robot: &Robot,
    seconds: f64,
    policy: impl Fn(f64) -> f64,
) -> (f64, bool) {
    let cfg = EnvConfig {
        time_limit_s: seconds,
        ..EnvConfig::default()
    };
    let mut env = Env::new(model, robot, cfg).unwrap();
    env.reset(Start::Pose {
        roll: 0.0,
        roll_rate: 0.0,
        legs: [0.0; 4],
    })
    .unwrap();
    let mut max_phi: f64 = 0.0;
    let mut t = 0.0;
    loop {
        let step = env.step(policy(t)).unwrap();
        t = step.info.t;
        max_phi = max_phi.max(step.obs.phi.abs());
        assert!(!step.info.unstable, "unstable physics at t = {t}");
        if step.terminated || step.truncated {
            return (max_phi, step.terminated);
        }
    }
}

#[test]
fn mass_height_and_length_match_the_paper() {
    let (model, robot) = load();
    let mass = robot.mass(&model);
    assert!((mass - 5.0).abs() <= 0.05, "mass {mass}");
    assert!(
        (robot.standing_height - 0.95).abs() <= 0.02,
        "height {}",
        robot.standing_height
    );
    assert!(
        (robot.body_length - 1.0).abs() <= 0.02,
        "length {}",
        robot.body_length
    );
    // Legs shorter than the half-chord, so the push-up after landing works.
    let half_chord = robot.arc_radius * robot.edge_angle.sin();
    assert!(
        robot.leg_length < half_chord,
        "legs {} vs half-chord {half_chord}",
        robot.leg_length
    );
}

#[test]
fn inverted_rest_is_stable_with_zero_action() {
    let (model, robot) = load();
    let (max_phi, recovered) = open_loop(&model, &robot, 10.0, |_| 0.0);
    assert!(!recovered);
    assert!(max_phi < 0.05, "zero action rolled it to {max_phi} rad");
    // A small release rocks and decays back: still far below the edge.
    let mut env = Env::new(
        &model,
        &robot,
        EnvConfig {
            time_limit_s: 10.0,
            ..EnvConfig::default()
        },
    )
    .unwrap();
    env.reset(Start::Pose {
        roll: 0.3,
        roll_rate: 0.0,
        legs: [0.0; 4],
    })
    .unwrap();
    let mut worst: f64 = 0.0;
    loop {
        let s = env.step(0.0).unwrap();
        worst = worst.max(s.obs.phi.abs());
        if s.truncated {
            break;
        }
    }
    assert!(worst < robot.edge_angle, "{worst}");
}

#[test]
fn a_single_maximal_push_does_not_flip_it() {
    let (model, robot) = load();
    let period = measure_period(&model, &robot, 5f64.to_radians()).unwrap();
    let half = period / 2.0;
    for sign in [1.0, -1.0] {
        // Full action for one half rocking period, then zero.
        let (max_phi, recovered) =
            open_loop(&model, &robot, 20.0, |t| if t < half { sign } else { 0.0 });
        assert!(
            !recovered && max_phi < robot.edge_angle,
            "half-period push {sign}: {max_phi}"
        );
        // Any constant full action.
        let (max_phi, recovered) = open_loop(&model, &robot, 20.0, |_| sign);
        assert!(
            !recovered && max_phi < robot.edge_angle,
            "constant {sign}: {max_phi}"
        );
        assert!(max_phi < 0.8, "constant full action reached {max_phi} rad");
    }
}

/// When |φ| first passes the shell's edge in `trace` (s).
fn edge_time(trace: &shellflip::rollout::Trace, robot: &Robot) -> f64 {
    trace
        .samples
        .iter()
        .find(|s| s.obs.phi.abs() > robot.edge_angle)
        .expect("the swing flips the robot")
        .t
}

#[test]
fn the_scripted_swing_flips_it_by_resonance_and_it_stands() {
    let (model, robot) = load();
    let period = measure_period(&model, &robot, 5f64.to_radians()).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let mut swing = Swing::new(SwingGains::tuned(&REFERENCE));
    for seed in 0..5 {
        let trace = run_episode(&mut env, &mut swing, 0, seed).unwrap();
        let flip = edge_time(&trace, &robot);
        assert!(
            flip >= 2.0 * period,
            "seed {seed}: flipped at {flip} s, before 2 periods of {period} s"
        );
        assert!(swing_periods(&trace).unwrap() >= 2.0, "seed {seed}");
        assert!(
            trace.recovered_since().is_some(),
            "seed {seed}: flipped but did not end recovered"
        );
        assert!(!trace.unstable());
    }
}

/// The fastest scripted recovery we found (full-effort pumping, a kick as
/// early as 0.4 rad, a quick push-up): the edge after one rocking period,
/// standing about 5.3 s in. `docs/ddpg.md` uses it to bound what the learned
/// policy can reach on this model.
#[test]
fn full_effort_swing_reaches_the_edge_within_one_period() {
    let (model, robot) = load();
    let period = measure_period(&model, &robot, 5f64.to_radians()).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let mut swing = Swing::new(SwingGains {
        gain: 1.0,
        min_switch_s: 0.3,
        finisher: FinisherGains {
            kick_at: 0.4,
            upright_at: 2.6,
            fold_hold_s: 0.1,
            push_rate: 1.0,
        },
    });
    for seed in 0..5 {
        let trace = run_episode(&mut env, &mut swing, 0, seed).unwrap();
        let edge = edge_time(&trace, &robot);
        assert!(
            edge < period,
            "seed {seed}: edge at {edge} s, period {period} s"
        );
        assert_eq!(swing_periods(&trace), Some(1.0), "seed {seed}");
        let since = trace.recovered_since().expect("it ends recovered");
        assert!(
            (4.5..6.0).contains(&since),
            "seed {seed}: recovered at {since} s"
        );
    }
}

/// Reference starts for training: an episode can start from a state recorded
/// mid-flip, and two starts from one snapshot run identically.
#[test]
fn an_episode_can_start_from_a_recorded_state() {
    let (model, robot) = load();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let mut swing = Swing::new(SwingGains::tuned(&REFERENCE));
    let mut obs = env.reset(Start::Seed(3)).unwrap();
    let mut mid_flip = None;
    for _ in 0..1000 {
        obs = env.step(swing.act(&obs, env.dt())).unwrap().obs;
        if obs.phi.abs() > 2.0 {
            mid_flip = Some((env.snapshot(), obs));
            break;
        }
    }
    let (snap, seen) = mid_flip.expect("the swing gets past 2 rad");
    let run = |env: &mut Env| {
        let first = env
            .reset(Start::Snapshot {
                snapshot: &snap,
                world: None,
            })
            .unwrap();
        assert_eq!(env.data().time(), 0.0);
        assert_eq!(env.snapshot(), snap);
        let mut phis = vec![first.phi];
        for _ in 0..50 {
            phis.push(env.step(0.5).unwrap().obs.phi);
        }
        (first, phis)
    };
    let (first, a) = run(&mut env);
    // A step's observation reads MuJoCo's kinematics from before the last
    // 2 ms integration, a reset's from the state itself: one physics step apart.
    assert!((first.phi - seen.phi).abs() < 0.01, "{first:?} vs {seen:?}");
    assert!(
        (first.phi_dot - seen.phi_dot).abs() < 0.05,
        "{first:?} vs {seen:?}"
    );
    let (_, b) = run(&mut env);
    assert_eq!(a, b);
}

#[test]
fn standing_stays_recovered_with_zero_action() {
    let (model, robot) = load();
    let mut cfg = EnvConfig::default();
    cfg.recovery.hold_s = 100.0; // keep the episode going: we watch the criterion
    let mut env = Env::new(&model, &robot, cfg).unwrap();
    env.reset(Start::Keyframe(robot.key_standing)).unwrap();
    let mut held_from = None;
    for _ in 0..250 {
        let s = env.step(0.0).unwrap();
        match (held_from, s.info.recovered_since) {
            (None, Some(since)) => held_from = Some(since),
            (Some(a), Some(b)) => assert_eq!(a, b, "criterion broke and restarted"),
            (Some(_), None) => panic!("standing lost the recovered criterion at t = {}", s.info.t),
            (None, None) => assert!(s.info.t < 0.5, "not recovered after settling"),
        }
    }
    assert!(held_from.is_some_and(|t| t < 0.5));
}

#[test]
fn same_seed_same_trajectory_bitwise() {
    let (model, robot) = load();
    let run = |seed| {
        let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
        let mut out: Vec<Observation> = vec![env.reset(Start::Seed(seed)).unwrap()];
        for i in 0..300 {
            let a = ((i as f64) * 0.05).sin();
            out.push(env.step(a).unwrap().obs);
        }
        out
    };
    let a = run(42);
    let b = run(42);
    let bits = |v: &[Observation]| -> Vec<u64> {
        v.iter()
            .flat_map(|o| o.to_array())
            .map(f64::to_bits)
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(
        bits(&a),
        bits(&run(43)),
        "different seeds give different starts"
    );
}

#[test]
fn non_finite_actions_are_errors_and_change_nothing() {
    let (model, robot) = load();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    env.reset(Start::Seed(1)).unwrap();
    env.step(0.5).unwrap();
    let state = |env: &Env<'_>| -> Vec<f64> {
        env.data()
            .qpos()
            .iter()
            .chain(env.data().qvel())
            .copied()
            .collect()
    };
    let before = state(&env);
    let t = env.data().time();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert!(matches!(env.step(bad), Err(EnvError::NonFiniteAction(_))));
    }
    assert_eq!(before, state(&env));
    assert_eq!(t, env.data().time());
    assert!(
        env.step(0.0).is_ok(),
        "the episode goes on after a refused action"
    );
}

#[test]
fn blown_up_physics_truncates_cleanly() {
    // A hip servo of absurd stiffness and no torque cap at a coarse step: the
    // explicit integration diverges within a few steps.
    let xml = std::fs::read_to_string(MJCF)
        .unwrap()
        .replace(
            r#"<option timestep="0.002"/>"#,
            r#"<option timestep="0.02"/>"#,
        )
        .replace(
            r#"forcelimited="true" forcerange="-18 18""#,
            r#"forcelimited="true" forcerange="-1e12 1e12""#,
        )
        .replace(
            r#"gainprm="60" biasprm="0 -60 -1""#,
            r#"gainprm="1e7" biasprm="0 -1e7 0""#,
        );
    let model = Model::from_xml_str(&xml).unwrap();
    let robot = Robot::new(&model).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let mut ctrl = Swing::new(SwingGains::tuned(&REFERENCE));
    let trace = run_episode(&mut env, &mut ctrl, 0, 0).unwrap();
    assert!(
        trace.unstable(),
        "expected the episode to end unstable: {:?}",
        trace.events
    );
    assert!(trace.samples.len() < 100);
    for s in &trace.samples {
        assert!(s.obs.to_array().iter().all(|x| x.is_finite()));
    }
    assert!(
        env.step(0.0).is_err(),
        "an ended episode refuses further steps"
    );
    ctrl.reset();
}

#[test]
fn linearization_has_the_state_space_shape() {
    let (model, robot) = load();
    let mut data = Data::new(&model).unwrap();
    data.reset_keyframe(robot.key_inverted).unwrap();
    data.forward().unwrap();
    let lin = transition_fd(&mut data, 1e-6, true).unwrap();
    let n = 2 * model.nv();
    assert_eq!((lin.a.nrows(), lin.a.ncols()), (n, n));
    assert_eq!((lin.b.nrows(), lin.b.ncols()), (n, model.nu()));
    assert!(lin.a.iter().chain(lin.b.iter()).all(|x| x.is_finite()));
    // A hip target moves the hip velocity in one step.
    let hip_dof = robot.hip_dof[0];
    assert!(lin.b[(model.nv() + hip_dof, robot.hip_act[0])].abs() > 1e-6);
}

#[test]
fn model_errors_name_the_problem() {
    match Model::from_xml_str("<mujoco><worldbody><body><geom type='sphere'/></body></worldbody>") {
        Err(SimError::Load { message, .. }) => {
            assert!(message.contains("Line number"), "{message}")
        }
        other => panic!("malformed XML loaded: {:?}", other.is_ok()),
    }
    let no_gyro = std::fs::read_to_string(MJCF)
        .unwrap()
        .replace(r#"<gyro name="body_gyro" site="imu"/>"#, "");
    let model = Model::from_xml_str(&no_gyro).unwrap();
    let err = Robot::new(&model).unwrap_err();
    assert_eq!(err.to_string(), "model has no sensor named 'body_gyro'");
}

fn inspect(path: &std::path::Path) -> (i32, String, String) {
    shellflip(&["inspect".as_ref(), path.as_os_str()])
}

#[test]
fn inspect_reports_the_model_and_refuses_bad_files() {
    let (code, stdout, _) = inspect(MJCF.as_ref());
    assert_eq!(code, 0);
    for key in [
        "total mass",
        "standing height",
        "body length",
        "edge angle",
        "rocking period",
        "hip_fl",
    ] {
        assert!(stdout.contains(key), "missing {key} in\n{stdout}");
    }
    let dir = std::env::temp_dir().join(format!("shellflip-foundation-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let malformed = dir.join("malformed.xml");
    std::fs::write(
        &malformed,
        "<mujoco>\n  <worldbody>\n    <body>\n</mujoco>\n",
    )
    .unwrap();
    let no_hip = dir.join("nohip.xml");
    std::fs::write(
        &no_hip,
        std::fs::read_to_string(MJCF)
            .unwrap()
            .replace("hip_fr", "hip_xx"),
    )
    .unwrap();
    let cases = [
        (dir.join("missing.xml"), "no such file"),
        (malformed, "Line number=3"),
        (no_hip, "no joint named 'hip_fr'"),
    ];
    for (path, needle) in cases {
        let (code, stdout, stderr) = inspect(&path);
        assert_eq!(code, 2, "{}: {stderr}", path.display());
        // A model that loads but breaks the robot contract has its problems
        // listed on stdout (`tests/robots.rs`); one that does not load, none.
        if needle.starts_with("no joint") {
            assert_eq!(
                stdout,
                "model has no joint named 'hip_fr'\nmodel has no actuator named 'hip_fr'\n"
            );
        } else {
            assert!(stdout.is_empty());
        }
        assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(needle),
            "{stderr}"
        );
        assert!(!stderr.contains("panicked"));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_mujoco_fatal_error_becomes_an_error_value() {
    // A stack too small for the standing robot's contacts (but enough to
    // compile): mj_step calls mju_error, which must not exit the process.
    let xml = std::fs::read_to_string(MJCF).unwrap().replace(
        r#"<option timestep="0.002"/>"#,
        r#"<option timestep="0.002"/><size nstack="800"/>"#,
    );
    let model = Model::from_xml_str(&xml).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.reset_keyframe(1).unwrap();
    let err = (0..100)
        .find_map(|_| data.step().err())
        .expect("a stack overflow error");
    assert!(
        matches!(&err, SimError::Mujoco(m) if m.to_lowercase().contains("stack")),
        "{err}"
    );
}

#[test]
fn keyframe_reset_and_state_copy_refuse_bad_input_and_copy_exactly() {
    let (model, robot) = load();
    let mut data = Data::new(&model).unwrap();
    // A keyframe the model does not have is an error value, not a panic.
    let err = data.reset_keyframe(model.nkey()).unwrap_err();
    assert!(
        matches!(&err, SimError::Invalid(m) if m.contains("keyframe")),
        "{err}"
    );
    // So is copying the state of another model's simulation.
    let other_model = Model::from_xml_file(MJCF).unwrap();
    let other = Data::new(&other_model).unwrap();
    assert!(matches!(data.copy_from(&other), Err(SimError::Invalid(_))));
    // Within one model the copy is exact, the changed model it steps with
    // included: both go on identically.
    data.use_changed_model(|m| m.set_gravity([0.0, 2.0, -9.81]))
        .unwrap();
    data.reset_keyframe(robot.key_inverted).unwrap();
    for _ in 0..50 {
        data.step().unwrap();
    }
    let mut copy = Data::new(&model).unwrap();
    copy.copy_from(&data).unwrap();
    for _ in 0..200 {
        data.step().unwrap();
        copy.step().unwrap();
    }
    assert_eq!((copy.time(), copy.qpos()), (data.time(), data.qpos()));
    assert!(data.qvel().iter().any(|v| v.abs() > 1e-3), "it moved");
    // Contact forces come back through the same guard: the shell rests on the floor.
    assert!(data.ncon() > 0);
    let force: f64 = (0..data.ncon())
        .map(|i| data.contact(i).unwrap().normal_force)
        .sum();
    assert!(force > 1.0, "{force}");
}

#[test]
fn a_mujoco_error_inside_a_step_ends_the_episode() {
    // The stack of the test above (the robot's parts are measured on the
    // full model: that takes steps too).
    let xml = std::fs::read_to_string(MJCF).unwrap().replace(
        r#"<option timestep="0.002"/>"#,
        r#"<option timestep="0.002"/><size nstack="800"/>"#,
    );
    let model = Model::from_xml_str(&xml).unwrap();
    let (_, robot) = load();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    env.reset(Start::Keyframe(robot.key_standing)).unwrap();
    let err = (0..100)
        .find_map(|_| env.step(0.0).err())
        .expect("a stack overflow error");
    assert!(
        matches!(&err, EnvError::Sim(SimError::Mujoco(m)) if m.to_lowercase().contains("stack")),
        "{err}"
    );
    // The half-stepped state is never stepped again.
    assert_eq!(env.step(0.0).unwrap_err(), EnvError::EpisodeOver);

    // Up to the user's error the kind and the typed source are kept.
    let user = Error::from(err.clone());
    assert_eq!(user.kind(), ErrorKind::Mujoco);
    let source = std::error::Error::source(&user).expect("the EnvError is the source");
    assert_eq!(source.downcast_ref::<EnvError>(), Some(&err));
    let sim = std::error::Error::source(source).expect("the SimError is its source");
    assert!(matches!(
        sim.downcast_ref::<SimError>(),
        Some(SimError::Mujoco(_))
    ));
    let refused = Error::from(EnvError::EpisodeOver);
    assert_eq!(refused.kind(), ErrorKind::Action);
}

#[test]
fn errors_keep_their_kind_from_the_simulator_to_the_user() {
    let missing = Error::from(
        Model::from_xml_file("no/such/robot.xml")
            .err()
            .expect("refused"),
    );
    assert_eq!(missing.kind(), ErrorKind::Model);
    let source = std::error::Error::source(&missing).expect("a source");
    assert!(matches!(
        source.downcast_ref::<SimError>(),
        Some(SimError::Load { .. })
    ));
    // A refused environment setting names its field, as config.json spells it.
    let (model, robot) = load();
    let cfg = EnvConfig {
        control_hz: -1.0,
        ..EnvConfig::default()
    };
    let err = Env::new(&model, &robot, cfg).err().expect("refused");
    assert_eq!(err.kind(), ErrorKind::Invalid);
    assert_eq!(err.settings(), ["control_hz"]);
}

#[test]
fn model_accessors_refuse_ids_out_of_range() {
    let (model, robot) = load();
    use shellflip::sim::ObjType;
    let joints = model.count(ObjType::Joint);
    assert_eq!(model.name(ObjType::Joint, joints - 1), "knee_hr");
    assert_eq!(model.name(ObjType::Joint, joints), "");
    assert_eq!(model.name(ObjType::Body, usize::MAX), "");
    // An id past the end panics (a bug of the caller) instead of reading past the array.
    let past = |f: &dyn Fn()| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).is_err();
    assert!(past(&|| {
        model.jnt_qposadr(joints);
    }));
    assert!(past(&|| {
        model.sensor_span(model.count(ObjType::Sensor));
    }));
    assert!(past(&|| {
        model.geom(model.ngeom());
    }));
    assert!(past(&|| {
        model.actuator_ctrlrange(model.nu());
    }));
    assert!(past(&|| {
        model.mesh_vertices(model.count(ObjType::Mesh));
    }));
    // In range, the same accessors answer.
    assert_eq!(model.jnt_qposadr(0), robot.root_qpos);
    assert!(!model.mesh_vertices(0).is_empty());
}
