//! A user's own robot: the contract `inspect` checks (docs/robot.md), the
//! controller constants derived from the loaded model, and the second robot
//! in the repository (`mjcf/small.xml`) recovered by every classical controller.

use shellflip::control::energy::EnergyGains;
use shellflip::control::lqr::LqrGains;
use shellflip::control::pid::PidGains;
use shellflip::control::swing::SwingGains;
use shellflip::control::tuning::{Tuning, REFERENCE};
use shellflip::robot::Robot;
use shellflip::sim::Model;

mod common;
use common::{load, shellflip, MJCF};

/// The second robot.
const SMALL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/small.xml");

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("shellflip-robots-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> (i32, String, String) {
    let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_ref()).collect();
    shellflip(&args)
}

#[test]
fn inspect_lists_every_contract_violation_at_once() {
    let xml = std::fs::read_to_string(MJCF).unwrap();
    let mut broken = xml.clone();
    for (from, to) in [
        // a missing part
        (r#"<geom name="floor""#, r#"<geom name="ground""#),
        // a sensor of the right size but the wrong type
        (
            r#"<gyro name="body_gyro" site="imu"/>"#,
            r#"<accelerometer name="body_gyro" site="imu"/>"#,
        ),
        // a touch sensor that is not one
        (
            r#"<touch name="foot_hr_touch" site="foot_hr"/>"#,
            r#"<jointpos name="foot_hr_touch" joint="knee_hr"/>"#,
        ),
        // an actuator on the wrong joint
        (
            r#"<general name="hip_fl" class="hip_servo" joint="hip_fl"/>"#,
            r#"<general name="hip_fl" class="hip_servo" joint="knee_fl"/>"#,
        ),
        // a joint of the wrong type, and one about the wrong axis
        (
            r#"<joint name="knee_hr" class="knee"/>"#,
            r#"<joint name="knee_hr" class="knee" type="slide"/>"#,
        ),
        (
            r#"<joint name="hip_hl" class="hip"/>"#,
            r#"<joint name="hip_hl" class="hip" axis="0 1 0"/>"#,
        ),
        // a missing keyframe
        (
            r#"<key name="standing" qpos="0 0 0.40 1 0 0 0 0 0 0 0 0 0 0 0"/>"#,
            "",
        ),
    ] {
        assert!(broken.contains(from), "{from}");
        broken = broken.replace(from, to);
    }
    let d = scratch("contract");
    let path = d.join("broken.xml");
    std::fs::write(&path, &broken).unwrap();
    let (code, stdout, stderr) = run(&["inspect", path.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        lines,
        [
            "model has no geom named 'floor'",
            "actuator 'hip_fl' must drive joint 'hip_fl'",
            "joint 'hip_hl' must turn about the body's long (x) axis, its axis is (0, 1, 0)",
            "joint 'knee_hr' must be a hinge",
            "sensor 'foot_hr_touch' must be a touch sensor (1 value), it is a sensor of another type with 1 value",
            "sensor 'body_gyro' must be a gyro (3 values), it is a sensor of another type with 3 values",
            "model has no keyframe named 'standing'",
        ],
        "{stdout}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("error: ")
            && stderr.contains("breaks the robot contract (docs/robot.md) in 7 places")
            && stderr.contains("the first: model has no geom named 'floor'"),
        "{stderr}"
    );
    // The JSON form lists the same problems; every other command stops at
    // the first with the count of the rest.
    let (code, stdout, _) = run(&["inspect", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 2);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["contract_violations"].as_array().unwrap().len(), 7);
    let (code, _, stderr) = run(&["eval", path.to_str().unwrap(), "--controller", "pid"]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("model has no geom named 'floor' (and 6 more problems"),
        "{stderr}"
    );
    // The model the repository ships meets the contract, and so does the second robot.
    for good in [MJCF, SMALL] {
        let (code, stdout, stderr) = run(&["inspect", good]);
        assert_eq!(code, 0, "{good}: {stderr}");
        assert!(stdout.contains("derived constants"), "{stdout}");
    }
    let _ = std::fs::remove_dir_all(d);
}

/// The constants derived from robot.xml are exactly the ones every figure
/// of the docs was measured with (the literals the controllers had before
/// they were derived).
#[test]
fn robot_xml_derives_exactly_the_constants_it_was_tuned_with() {
    let (model, robot) = load();
    let t = Tuning::measure(&model, &robot).unwrap();
    assert_eq!(t.period_s, 2.9);
    assert!(
        (t.edge_angle / REFERENCE.edge_angle - 1.0).abs() < 1e-3,
        "{t:?}"
    );
    assert!(
        (t.edge_energy_j / REFERENCE.edge_energy_j - 1.0).abs() < 1e-2,
        "{t:?}"
    );
    let pid = PidGains::tuned(&t);
    assert_eq!(
        (pid.target_amplitude, pid.ki, pid.omega, pid.min_switch_s),
        (1.4, 0.05, std::f64::consts::TAU / 2.9, 0.3)
    );
    let f = pid.finisher;
    assert_eq!(
        (f.kick_at, f.upright_at, f.fold_hold_s, f.push_rate),
        (1.0, 2.6, 0.5, 0.5)
    );
    let e = EnergyGains::tuned(&t);
    assert_eq!((e.target_angle, e.k, e.min_switch_s), (1.4, 0.2, 0.3));
    let l = LqrGains::tuned(&t);
    assert_eq!((l.margin, l.omega), (0.3, std::f64::consts::TAU / 2.9));
    let b = SwingGains::bangbang(&t);
    let bf = b.finisher;
    assert_eq!(
        (b.min_switch_s, bf.kick_at, bf.fold_hold_s, bf.push_rate),
        (0.3, 0.3, 0.1, 1.0)
    );
    assert_eq!(SwingGains::tuned(&t), SwingGains::tuned(&REFERENCE));
}

/// The second robot is measured, not assumed: a shorter period and a smaller
/// edge angle give a faster debounce and an earlier kick.
#[test]
fn the_second_robot_derives_its_own_constants() {
    let model = Model::from_xml_file(SMALL).unwrap();
    let robot = Robot::new(&model).unwrap();
    let t = Tuning::measure(&model, &robot).unwrap();
    assert!((1.6..2.0).contains(&t.period_s), "{t:?}");
    let edge = (0.08f64 / 0.30).acos();
    assert!((t.edge_angle - edge).abs() < 1e-3, "{t:?}");
    let pid = PidGains::tuned(&t);
    assert!((pid.omega - std::f64::consts::TAU / t.period_s).abs() < 1e-12);
    assert!(pid.min_switch_s < 0.25, "{pid:?}");
    assert!(pid.finisher.kick_at < 1.0, "{pid:?}");
    // Energy: the same effort per fraction of the edge energy as on robot.xml.
    let k = EnergyGains::tuned(&t).k;
    assert!((k * t.edge_energy_j / (0.2 * REFERENCE.edge_energy_j) - 1.0).abs() < 0.02);
}

/// Success rate of `controller` on 20 seeded episodes of `mjcf`.
fn success(mjcf: &str, controller: &str) -> f64 {
    let (code, stdout, stderr) = run(&[
        "eval",
        mjcf,
        "--controller",
        controller,
        "--episodes",
        "20",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    v["success_rate"].as_f64().unwrap()
}

/// docs/robot.md's table for the second robot: every classical controller
/// recovers ≥ 95 % of 20 seeded episodes with the constants derived from the
/// model (LQR through its guard against a stuck filter: without it two of
/// the 20 stall rocking about a tilted rest, docs/robot.md).
#[test]
fn every_classical_controller_recovers_the_second_robot() {
    for c in ["pid", "lqr", "energy", "swing", "bangbang"] {
        let s = success(SMALL, c);
        assert!(s >= 0.95, "{c}: {s}");
    }
}

/// Like robot.xml, the second robot needs resonance: a constant full action
/// of either sign, or one full swing for half a rocking period, leaves it
/// far from its edge.
#[test]
fn one_maximal_push_does_not_flip_the_second_robot() {
    use shellflip::env::{Env, EnvConfig, Start};
    let model = Model::from_xml_file(SMALL).unwrap();
    let robot = Robot::new(&model).unwrap();
    let half_period = Tuning::measure(&model, &robot).unwrap().period_s / 2.0;
    let cfg = EnvConfig {
        time_limit_s: 5.0,
        ..EnvConfig::default()
    };
    let mut env = Env::new(&model, &robot, cfg).unwrap();
    let policies: [(&str, &dyn Fn(f64) -> f64); 3] = [
        ("+1", &|_| 1.0),
        ("-1", &|_| -1.0),
        ("half period", &|t| if t < half_period { 1.0 } else { 0.0 }),
    ];
    for (name, policy) in policies {
        env.reset(Start::Pose {
            roll: 0.0,
            roll_rate: 0.0,
            legs: [0.0; 4],
        })
        .unwrap();
        let (mut t, mut max_phi) = (0.0, 0.0f64);
        loop {
            let step = env.step(policy(t)).unwrap();
            t = step.info.t;
            max_phi = max_phi.max(step.obs.phi.abs());
            assert!(!step.terminated, "{name}: recovered");
            if step.truncated {
                break;
            }
        }
        assert!(
            max_phi < 0.5 * robot.edge_angle,
            "{name}: {max_phi} rad of an edge at {}",
            robot.edge_angle
        );
        eprintln!("{name}: largest |phi| {:.1} deg", max_phi.to_degrees());
    }
}
