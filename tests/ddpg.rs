//! DDPG with real MuJoCo and real libtorch: learning, checkpoints, exact
//! resume, bad run directories, and batch norm in eval mode.

use shellflip::control::Controller;
use shellflip::ddpg::{features, Agent, Dims, Hyper, Net, Policy, Role, FEAT_DIM};
use shellflip::env::{Env, EnvConfig, Start};
use shellflip::error::ErrorKind;
use shellflip::rng::Rng;
use shellflip::robot::Robot;
use shellflip::sim::Model;
use shellflip::train::{checkpoint_path, resume, start, Outcome, Schedule};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use tch::Tensor;

const MJCF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml");
/// Episodes of every run's final evaluation.
const FINAL: usize = 4;

#[path = "common/runs.rs"]
mod runs;
use runs::{options, scratch, short, small, snapshot};

/// Mean return of `policy` (no noise) over a fixed seed set.
fn mean_return(policy: &Policy, seeds: &[u64]) -> f64 {
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let mut ctrl = shellflip::ddpg::Ddpg::new(policy.clone());
    let mut total = 0.0;
    for &seed in seeds {
        let trace = shellflip::rollout::run_episode(&mut env, &mut ctrl, 0, seed).unwrap();
        total += trace.samples.iter().map(|s| s.reward).sum::<f64>();
    }
    total / seeds.len() as f64
}

/// Loads the agent of a finished or interrupted run.
fn agent_of(dir: &Path, hyper: &Hyper) -> Agent {
    Agent::load(&checkpoint_path(dir), hyper).unwrap().0
}

/// Every tensor of the online networks (the second critic's too), as raw bits.
fn weight_bits(agent: &Agent) -> Vec<(String, Vec<u32>)> {
    let mut out = Vec::new();
    let mut nets = vec![("actor", &agent.actor), ("critic", &agent.critic)];
    nets.extend(agent.critic2.as_ref().map(|c2| ("critic2", &c2.net)));
    for (prefix, net) in nets {
        for (name, t) in net.named() {
            let t = t.detach().contiguous();
            let n = t.numel();
            let mut v = vec![0f32; n];
            t.copy_data(&mut v, n);
            out.push((
                format!("{prefix}.{name}"),
                v.iter().map(|x| x.to_bits()).collect(),
            ));
        }
    }
    out
}

#[test]
fn short_run_improves_returns_and_writes_a_run_directory() {
    let dir = scratch("ddpg", "improve");
    let stop = AtomicBool::new(false);
    let hyper = small();
    let initial = Agent::new(hyper.clone(), Dims::SWING, 11).unwrap();
    let seeds = [101, 102, 103];
    let before = mean_return(initial.policy(), &seeds);
    let outcome = start(
        Path::new(MJCF),
        &dir,
        11,
        1,
        hyper.clone(),
        short(8_000),
        &options(FINAL, &stop, None),
    )
    .unwrap();
    let Outcome::Finished(row) = outcome else {
        panic!("run was interrupted")
    };
    assert_eq!(row.episodes, 4);
    let policy = Policy::load(&checkpoint_path(&dir)).unwrap();
    let after = mean_return(&policy, &seeds);
    // Doing nothing scores ≈ −197 on these seeds; a few thousand steps of
    // learning buy a few points of pumping (measured with one-step returns:
    // −193.5 → −188.3).
    assert!(
        after > before + 2.0,
        "return did not improve: {before:.1} → {after:.1}"
    );

    let config: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["seed"], 11);
    assert_eq!(config["threads"], 1);
    assert_eq!(config["schedule"]["steps"], 8_000);
    assert_eq!(config["hyper"]["actor_hidden"], serde_json::json!([32, 32]));
    let eval: shellflip::metrics::Table2 =
        serde_json::from_slice(&std::fs::read(dir.join("eval.json")).unwrap()).unwrap();
    assert_eq!(eval, row);
    assert!(checkpoint_path(&dir).is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn checkpoint_round_trip_is_bit_identical() {
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let hyper = Hyper {
        warmup_steps: 200,
        ..small()
    };
    let mut agent = Agent::new(hyper.clone(), Dims::SWING, 5).unwrap();
    agent
        .episode(&mut env, |e| Ok(e.reset(Start::Seed(1))?))
        .unwrap();
    let dir = scratch("ddpg", "roundtrip");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.bin");
    agent.save(&path, &serde_json::json!({"k": 1})).unwrap();
    let (loaded, extra) = Agent::load(&path, &hyper).unwrap();
    assert_eq!(extra, serde_json::json!({"k": 1}));
    assert_eq!(weight_bits(&agent), weight_bits(&loaded));
    assert_eq!(agent.counters, loaded.counters);

    let mut rng = Rng::new(3);
    let xs: Vec<f32> = (0..16 * FEAT_DIM)
        .map(|_| rng.range(-2.0, 2.0) as f32)
        .collect();
    let s = Tensor::from_slice(&xs).view([16, FEAT_DIM as i64]);
    let out = |a: &Agent| -> Vec<u32> {
        let y = tch::no_grad(|| a.actor.forward(&s, None, false, &hyper)).contiguous();
        let mut v = vec![0f32; 16];
        y.copy_data(&mut v, 16);
        v.iter().map(|x| x.to_bits()).collect()
    };
    assert_eq!(out(&agent), out(&loaded));
    let (mut p, mut q) = (agent.policy().clone(), loaded.policy().clone());
    for row in xs.chunks(FEAT_DIM) {
        let f: [f32; FEAT_DIM] = row.try_into().unwrap();
        assert_eq!(p.act_features(&f).to_bits(), q.act_features(&f).to_bits());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resumed_run_ends_with_the_same_weights_from_either_layout() {
    let stop = AtomicBool::new(false);
    let hyper = small();
    let straight = scratch("ddpg", "straight");
    let broken = scratch("ddpg", "broken");
    start(
        Path::new(MJCF),
        &straight,
        7,
        1,
        hyper.clone(),
        short(5_000),
        &options(FINAL, &stop, None),
    )
    .unwrap();
    let first = start(
        Path::new(MJCF),
        &broken,
        7,
        1,
        hyper.clone(),
        short(5_000),
        &options(FINAL, &stop, Some(2_500)),
    )
    .unwrap();
    let Outcome::Interrupted { env_steps } = first else {
        panic!("expected an interruption")
    };
    assert!(
        (2_500..5_000).contains(&env_steps),
        "stopped at {env_steps}"
    );
    assert!(!broken.join("eval.json").exists());
    // Written as earlier builds wrote a run: it resumes all the same.
    to_the_earlier_layout(&broken);
    let text = std::fs::read_to_string(broken.join("config.json")).unwrap();
    assert!(!text.contains("schedule") && text.contains("eval_every"));
    let second = resume(Path::new(MJCF), &broken, &options(FINAL, &stop, None)).unwrap();
    assert!(matches!(second, Outcome::Finished(_)));
    let (a, b) = (agent_of(&straight, &hyper), agent_of(&broken, &hyper));
    assert_eq!(a.counters, b.counters);
    assert_eq!(weight_bits(&a), weight_bits(&b));
    assert_eq!(
        std::fs::read(straight.join("eval.json")).unwrap(),
        std::fs::read(broken.join("eval.json")).unwrap()
    );
    std::fs::remove_dir_all(&straight).unwrap();
    std::fs::remove_dir_all(&broken).unwrap();
}

#[test]
fn bad_run_directories_fail_in_one_line_and_change_nothing() {
    let stop = AtomicBool::new(false);
    let mjcf = Path::new(MJCF);
    let one_line = |e: &shellflip::error::Error| {
        let s = e.to_string();
        assert!(!s.contains('\n') && !s.is_empty(), "not one line: {s:?}");
    };

    // Missing run directory.
    let missing = scratch("ddpg", "missing");
    let err = resume(mjcf, &missing, &options(FINAL, &stop, None)).unwrap_err();
    one_line(&err);
    assert_eq!(err.kind(), ErrorKind::NoRun, "{err}");
    assert!(!missing.exists());

    // A small interrupted run to damage.
    let good = scratch("ddpg", "good");
    let hyper = small();
    let schedule = Schedule {
        eval_every: 100_000,
        ..short(600)
    };
    let opts = options(FINAL, &stop, Some(1));
    start(mjcf, &good, 1, 1, hyper.clone(), schedule.clone(), &opts).unwrap();

    // Corrupt checkpoint: one flipped byte.
    let corrupt = scratch("ddpg", "corrupt");
    std::fs::create_dir_all(&corrupt).unwrap();
    for f in ["config.json", "checkpoint.bin"] {
        std::fs::copy(good.join(f), corrupt.join(f)).unwrap();
    }
    let mut bytes = std::fs::read(corrupt.join("checkpoint.bin")).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(corrupt.join("checkpoint.bin"), &bytes).unwrap();
    let before = snapshot(&corrupt);
    let err = resume(mjcf, &corrupt, &options(FINAL, &stop, None)).unwrap_err();
    one_line(&err);
    assert_eq!(err.kind(), ErrorKind::CorruptCheckpoint, "{err}");
    assert_eq!(snapshot(&corrupt), before);

    // Truncated checkpoint.
    std::fs::write(corrupt.join("checkpoint.bin"), &bytes[..100]).unwrap();
    let before = snapshot(&corrupt);
    let err = resume(mjcf, &corrupt, &options(FINAL, &stop, None)).unwrap_err();
    one_line(&err);
    assert_eq!(err.kind(), ErrorKind::CorruptCheckpoint, "{err}");
    assert_eq!(snapshot(&corrupt), before);

    // A checkpoint of another network shape under this run's config.json.
    let other = scratch("ddpg", "other");
    let wide = Hyper {
        actor_hidden: vec![16],
        ..hyper.clone()
    };
    start(mjcf, &other, 1, 1, wide, schedule.clone(), &opts).unwrap();
    let shaped = scratch("ddpg", "shaped");
    std::fs::create_dir_all(&shaped).unwrap();
    std::fs::copy(good.join("config.json"), shaped.join("config.json")).unwrap();
    std::fs::copy(other.join("checkpoint.bin"), shaped.join("checkpoint.bin")).unwrap();
    let before = snapshot(&shaped);
    let err = resume(mjcf, &shaped, &options(FINAL, &stop, None)).unwrap_err();
    one_line(&err);
    assert_eq!(err.kind(), ErrorKind::CheckpointMismatch, "{err}");
    assert_eq!(snapshot(&shaped), before);

    // A new run into a directory that holds one.
    let before = snapshot(&good);
    let err = start(
        mjcf,
        &good,
        1,
        1,
        hyper,
        schedule,
        &options(FINAL, &stop, None),
    )
    .unwrap_err();
    one_line(&err);
    assert_eq!(err.kind(), ErrorKind::RunExists, "{err}");
    assert_eq!(snapshot(&good), before);

    // The binary: `error: …` on one line, exit code 2, nothing written.
    let bin = env!("CARGO_BIN_EXE_shellflip");
    for dir in [&missing, &corrupt, &shaped] {
        let before = dir.exists().then(|| snapshot(dir));
        let out = std::process::Command::new(bin)
            .args(["train", MJCF, "--resume"])
            .arg(dir)
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(2),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.starts_with("error: ") && err.trim_end().lines().count() == 1,
            "{err:?}"
        );
        assert_eq!(dir.exists().then(|| snapshot(dir)), before);
    }
    let out = std::process::Command::new(bin)
        .args(["eval", MJCF, "--controller", "ddpg", "--policy"])
        .arg(&corrupt)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    for d in [&good, &corrupt, &other, &shaped] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn batch_norm_in_eval_mode_is_per_sample() {
    let hyper = Hyper::default();
    let mut rng = Rng::new(9);
    let actor = Net::new(Role::Actor, Dims::SWING, &hyper.actor_hidden, &mut rng);
    // Give the running statistics non-trivial values, as training would.
    let mut xs: Vec<f32> = (0..64 * FEAT_DIM)
        .map(|_| rng.range(-3.0, 3.0) as f32)
        .collect();
    let batch =
        |v: &[f32]| Tensor::from_slice(v).view([(v.len() / FEAT_DIM) as i64, FEAT_DIM as i64]);
    for _ in 0..20 {
        let _ = tch::no_grad(|| actor.forward(&batch(&xs), None, true, &hyper));
    }
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let state = features(&env.reset(Start::Seed(4)).unwrap());
    xs[..FEAT_DIM].copy_from_slice(&state);

    let first = |n: usize, train: bool| -> f32 {
        let y = tch::no_grad(|| actor.forward(&batch(&xs[..n * FEAT_DIM]), None, train, &hyper));
        y.double_value(&[0, 0]) as f32
    };
    let alone = first(1, false);
    for n in [2, 7, 64] {
        assert!(
            (first(n, false) - alone).abs() < 1e-6,
            "batch of {n}: {} vs {alone}",
            first(n, false)
        );
    }
    // The plain-number policy agrees with libtorch's eval mode.
    let mut policy = Policy::from_actor(&actor, hyper.bn_eps).unwrap();
    let mine = policy.act_features(&state) as f32;
    assert!(
        (mine - alone).abs() < 1e-6,
        "policy {mine} vs libtorch {alone}"
    );
    let mut ctrl = shellflip::ddpg::Ddpg::new(policy);
    let a = ctrl.act(&env.observation(), env.dt());
    assert!((a as f32 - alone).abs() < 1e-6);
    // Training mode, by contrast, normalizes by the batch (and moves the running statistics).
    assert!((first(7, true) - first(64, true)).abs() > 1e-6);
    assert!((first(1, false) - alone).abs() > 1e-7);
}

#[test]
fn training_throughput_with_and_without_updates() {
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let (with, without) = shellflip::bench::bench_training(&model, &robot, 3_000, 1).unwrap();
    eprintln!("env steps/s: {with:.0} with learning, {without:.0} without");
    assert!(with > 0.0 && without > 0.0, "{with} vs {without}"); // rates, not compared: timing varies with load
    let (nominal, randomized) =
        shellflip::bench::training_randomized_vs_nominal(&model, &robot, 1_000, 1).unwrap();
    assert!(
        nominal > 0.0 && randomized > 0.0,
        "{nominal} vs {randomized}"
    );
}

#[test]
fn default_run_directory_is_named_by_utc_time() {
    assert_eq!(shellflip::train::utc_stamp(0), "19700101T000000Z");
    assert_eq!(
        shellflip::train::utc_stamp(1_700_000_000),
        "20231114T221320Z"
    );
    assert_eq!(shellflip::train::utc_stamp(951_825_600), "20000229T120000Z");
    assert!(shellflip::train::default_run_dir().starts_with("runs"));
}

#[test]
fn exploration_noise_fades_so_a_standing_robot_can_recover() {
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    // A warm-up episode (noise only) started on its feet: with the default
    // fade the legs keep still enough for the 0.5 s hold; with the full
    // warm-up noise up to upright they do not, and the goal is never seen.
    let mut run = |upright_std: f64| {
        let hyper = Hyper {
            noise_upright_std: upright_std,
            ..small()
        };
        let mut agent = Agent::new(hyper, Dims::SWING, 5).unwrap();
        agent
            .episode(&mut env, |e| {
                Ok(e.reset(Start::Keyframe(robot.key_standing))?)
            })
            .unwrap()
    };
    let faded = run(Hyper::default().noise_upright_std);
    assert!(faded.recovered, "faded noise: {faded:?}");
    let full = run(Hyper::default().warmup_noise_std);
    assert!(!full.recovered && full.length > 100, "full noise: {full:?}");
}

#[test]
fn reference_starts_span_a_whole_scripted_recovery() {
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    let states = shellflip::train::reference_states(&mut env, 7, 3).unwrap();
    assert_eq!(
        states,
        shellflip::train::reference_states(&mut env, 7, 3).unwrap()
    );
    // Three recoveries of about 10 s at 50 Hz, from lying inverted to the hold.
    assert!((1200..1800).contains(&states.len()), "{}", states.len());
    let phis: Vec<f64> = states
        .iter()
        .map(|s| {
            env.reset(Start::Snapshot {
                snapshot: &s.snapshot,
                world: None,
            })
            .unwrap()
            .phi
            .abs()
        })
        .collect();
    assert!(phis[0] < 0.1);
    assert!(phis.iter().filter(|&&p| p > 2.6).count() > 50);
    // From the last state (the push-up about done) a fresh agent, whose
    // actions are ≈ 0, stands: reference starts put the goal within reach.
    let mut agent = Agent::new(small(), Dims::SWING, 3).unwrap();
    let last = &states.last().unwrap().snapshot;
    let stats = agent
        .episode(&mut env, |e| {
            Ok(e.reset(Start::Snapshot {
                snapshot: last,
                world: None,
            })?)
        })
        .unwrap();
    assert!(stats.recovered, "{stats:?}");
}

#[test]
fn a_run_that_finds_nothing_restarts_seeded_and_resumes_exactly() {
    let stop = AtomicBool::new(false);
    // No attempt can have 1 000 recovered episodes by 1 500 steps: one restart.
    let hyper = small();
    let schedule = Schedule {
        restart_after: 1_500,
        restart_min_recovered: 1_000,
        max_restarts: 1,
        ..short(5_000)
    };
    let straight = scratch("ddpg", "restart-straight");
    let broken = scratch("ddpg", "restart-broken");
    let opts = options(FINAL, &stop, None);
    let mjcf = Path::new(MJCF);
    start(
        mjcf,
        &straight,
        7,
        1,
        hyper.clone(),
        schedule.clone(),
        &opts,
    )
    .unwrap();
    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(straight.join("validation.json")).unwrap()).unwrap();
    let restarts = file["restarts"].as_array().unwrap();
    assert_eq!(restarts.len(), 1, "{file}");
    let at = restarts[0]["env_steps"].as_u64().unwrap();
    assert!((1_500..2_600).contains(&at), "restarted at {at}");
    assert_eq!(
        restarts[0]["seed"].as_u64().unwrap(),
        shellflip::ddpg::restart_seed(7, 1)
    );
    assert!(
        restarts[0]["why"]
            .as_str()
            .unwrap()
            .contains("recovered training episodes after the warm-up"),
        "{file}"
    );
    let attempts: Vec<(u64, u64)> = file["validations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            (
                v["env_steps"].as_u64().unwrap(),
                v["attempt"].as_u64().unwrap(),
            )
        })
        .collect();
    assert!(attempts.iter().all(|&(s, a)| a == u64::from(s > at)));
    assert!(attempts.iter().any(|&(_, a)| a == 1), "{attempts:?}");
    let a = agent_of(&straight, &hyper);
    assert_eq!((a.counters.restarts, a.counters.attempt_start), (1, at));
    // The new attempt warmed up again: no updates during either warm-up.
    let learning_steps = a.counters.env_steps - 2 * hyper.warmup_steps;
    assert!(
        a.counters.updates <= learning_steps / hyper.update_every + 1,
        "{:?}",
        a.counters
    );
    // Interrupted before the restart and resumed: the same run, bit for bit.
    let first = start(
        mjcf,
        &broken,
        7,
        1,
        hyper.clone(),
        schedule.clone(),
        &options(FINAL, &stop, Some(1_000)),
    )
    .unwrap();
    assert!(matches!(first, Outcome::Interrupted { .. }));
    resume(mjcf, &broken, &opts).unwrap();
    let b = agent_of(&broken, &hyper);
    assert_eq!(a.counters, b.counters);
    assert_eq!(weight_bits(&a), weight_bits(&b));
    assert_eq!(
        std::fs::read(straight.join("eval.json")).unwrap(),
        std::fs::read(broken.join("eval.json")).unwrap()
    );
    // Without restarts the same seed never restarts.
    let never = scratch("ddpg", "restart-never");
    let off = Schedule {
        restart_after: 0,
        ..schedule.clone()
    };
    start(mjcf, &never, 7, 1, hyper.clone(), off, &opts).unwrap();
    let c = agent_of(&never, &hyper);
    assert_eq!((c.counters.restarts, c.counters.attempt_start), (0, 0));
    assert!(c.counters.updates > learning_steps / hyper.update_every + 1);
    // Later checks ask for a validation success: with 100 % asked, one more
    // restart comes 2 × 1 500 steps into the first attempt, not at 1 500.
    let strict = scratch("ddpg", "restart-strict");
    let want_success = Schedule {
        restart_min_recovered: 0,
        restart_min_success: 1.0,
        restart_after: 1_500,
        max_restarts: 1,
        ..short(6_000)
    };
    start(mjcf, &strict, 7, 1, hyper.clone(), want_success, &opts).unwrap();
    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(strict.join("validation.json")).unwrap()).unwrap();
    let restarts = file["restarts"].as_array().unwrap();
    assert_eq!(restarts.len(), 1, "{file}");
    let at = restarts[0]["env_steps"].as_u64().unwrap();
    assert!((3_000..4_100).contains(&at), "restarted at {at}");
    assert!(restarts[0]["why"]
        .as_str()
        .unwrap()
        .contains("best validation recovered"));
    for d in [&straight, &broken, &never, &strict] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// TD3's options and n-step returns together, as a sweep would try them.
fn td3_n_step() -> Hyper {
    Hyper {
        n_step: 3,
        twin_critics: true,
        target_noise: 0.2,
        target_noise_clip: 0.5,
        policy_delay: 2,
        ..small()
    }
}

#[test]
fn twin_critic_n_step_run_checkpoints_and_resumes_bit_exactly() {
    let stop = AtomicBool::new(false);
    let hyper = td3_n_step();
    let straight = scratch("ddpg", "td3-straight");
    let broken = scratch("ddpg", "td3-broken");
    let opts = options(FINAL, &stop, None);
    let mjcf = Path::new(MJCF);
    start(mjcf, &straight, 7, 1, hyper.clone(), short(5_000), &opts).unwrap();
    let first = start(
        mjcf,
        &broken,
        7,
        1,
        hyper.clone(),
        short(5_000),
        &options(FINAL, &stop, Some(2_500)),
    )
    .unwrap();
    assert!(matches!(first, Outcome::Interrupted { .. }));
    resume(Path::new(MJCF), &broken, &opts).unwrap();
    let (a, b) = (agent_of(&straight, &hyper), agent_of(&broken, &hyper));
    assert!(a.critic2.is_some());
    assert_eq!(a.counters, b.counters);
    let bits = weight_bits(&a);
    assert!(bits.iter().any(|(name, _)| name.starts_with("critic2.")));
    assert_eq!(bits, weight_bits(&b));
    assert_eq!(
        std::fs::read(straight.join("eval.json")).unwrap(),
        std::fs::read(broken.join("eval.json")).unwrap()
    );
    // Two networks, not one twice: the critics were drawn apart.
    let weights = |name: &str| bits.iter().find(|(n, _)| n == name).unwrap().1.clone();
    assert_ne!(weights("critic.l0.weight"), weights("critic2.l0.weight"));
    // Its checkpoint is refused for a run without the second critic.
    let one = Hyper {
        twin_critics: false,
        ..hyper.clone()
    };
    let err = Agent::load(&checkpoint_path(&straight), &one)
        .err()
        .unwrap();
    assert_eq!(err.kind(), ErrorKind::CheckpointMismatch, "{err}");
    std::fs::remove_dir_all(&straight).unwrap();
    std::fs::remove_dir_all(&broken).unwrap();
}

/// The checkpoint at `path` with its JSON header edited by `edit` (and its
/// checksum renewed): a checkpoint as an earlier build wrote it.
fn rewrite_header(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    use sha2::Digest;
    let magic = b"shellflip-ddpg-checkpoint-v1\n";
    let bytes = std::fs::read(path).unwrap();
    let body = &bytes[..bytes.len() - 32];
    let at = magic.len();
    let len = u64::from_le_bytes(body[at..at + 8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value =
        serde_json::from_slice(&body[at + 8..at + 8 + len]).unwrap();
    edit(&mut header);
    let head = serde_json::to_vec(&header).unwrap();
    let mut out = magic.to_vec();
    out.extend_from_slice(&(head.len() as u64).to_le_bytes());
    out.extend_from_slice(&head);
    out.extend_from_slice(&body[at + 8 + len..]);
    let sum = sha2::Sha256::digest(&out);
    out.extend_from_slice(&sum);
    std::fs::write(path, out).unwrap();
}

/// The checkpoint at `path` rewritten as a build before n-step returns and
/// TD3's options wrote it: without their hyperparameters in the header.
fn strip_new_hyperparameters(path: &Path) {
    rewrite_header(path, |header| {
        let hyper = header["hyper"].as_object_mut().unwrap();
        for key in [
            "n_step",
            "twin_critics",
            "target_noise",
            "target_noise_clip",
            "policy_delay",
        ] {
            assert!(hyper.remove(key).is_some(), "{key}");
        }
    });
}

/// A config.json (as JSON) in the shape of builds before the schedule had its
/// own object: the schedule's fields inside `hyper`.
fn schedule_into_hyper(config: &mut serde_json::Value) {
    let schedule = config.as_object_mut().unwrap().remove("schedule").unwrap();
    let schedule = schedule.as_object().unwrap().clone();
    config["hyper"].as_object_mut().unwrap().extend(schedule);
}

/// The run in `dir` rewritten as builds before the schedule had its own
/// object wrote it: config.json, the checkpoint's copy of it and its
/// header's hyperparameters all with the schedule inside `hyper`.
fn to_the_earlier_layout(dir: &Path) {
    let path = dir.join("config.json");
    let mut config: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let schedule = config["schedule"].clone();
    schedule_into_hyper(&mut config);
    std::fs::write(&path, serde_json::to_vec_pretty(&config).unwrap()).unwrap();
    rewrite_header(&checkpoint_path(dir), |header| {
        schedule_into_hyper(&mut header["extra"]["config"]);
        let hyper = header["hyper"].as_object_mut().unwrap();
        hyper.extend(schedule.as_object().unwrap().clone());
    });
}

#[test]
fn checkpoints_from_before_the_td3_options_still_load() {
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let mut env = Env::new(&model, &robot, EnvConfig::default()).unwrap();
    // A run of before: one-step returns, one critic.
    let hyper = Hyper {
        warmup_steps: 200,
        n_step: 1,
        ..small()
    };
    let mut agent = Agent::new(hyper.clone(), Dims::SWING, 5).unwrap();
    agent
        .episode(&mut env, |e| Ok(e.reset(Start::Seed(1))?))
        .unwrap();
    let dir = scratch("ddpg", "old-checkpoint");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.bin");
    agent.save(&path, &serde_json::json!({})).unwrap();
    strip_new_hyperparameters(&path);
    // For evaluation (the run's policy) and for resuming (the whole agent).
    let policy = Policy::load(&path).unwrap();
    let mut p = agent.policy().clone();
    let f = features(&env.reset(Start::Seed(2)).unwrap());
    assert_eq!(
        policy.clone().act_features(&f).to_bits(),
        p.act_features(&f).to_bits()
    );
    let (loaded, _) = Agent::load(&path, &hyper).unwrap();
    assert!(loaded.critic2.is_none());
    assert_eq!(weight_bits(&agent), weight_bits(&loaded));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_shaping_discount_is_the_learners_gamma() {
    let stop = AtomicBool::new(false);
    let dir = scratch("ddpg", "gamma");
    let hyper = Hyper {
        gamma: 0.99,
        ..small()
    };
    let schedule = Schedule {
        reference_episodes: 1,
        ..short(1_000)
    };
    let opts = options(FINAL, &stop, Some(0));
    let outcome = start(Path::new(MJCF), &dir, 1, 1, hyper, schedule, &opts).unwrap();
    assert!(matches!(outcome, Outcome::Interrupted { env_steps: 0 }));
    let config: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("config.json")).unwrap()).unwrap();
    for env in ["env", "env_wide"] {
        assert_eq!(config[env]["reward"]["shaping_discount"], 0.99, "{env}");
    }
    assert_eq!(
        EnvConfig::default().reward.shaping_discount,
        Hyper::default().gamma,
        "the defaults agree too"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run that the stopping rule ends (`Schedule::stop_when_done`) leaves a
/// finished run directory, and resuming it trains on to its steps exactly as
/// the same run without the rule.
#[test]
fn a_run_stopped_when_done_resumes_to_its_full_length_exactly() {
    let stop = AtomicBool::new(false);
    let hyper = small();
    let (plain, done) = (scratch("ddpg", "plain"), scratch("ddpg", "done"));
    let mjcf = Path::new(MJCF);
    start(
        mjcf,
        &plain,
        7,
        1,
        hyper.clone(),
        short(9_000),
        &options(FINAL, &stop, None),
    )
    .unwrap();
    let rule = Schedule {
        stop_when_done: 2,
        ..short(9_000)
    };
    let first = start(
        mjcf,
        &done,
        7,
        1,
        hyper.clone(),
        rule,
        &options(FINAL, &stop, Some(2_500)),
    )
    .unwrap();
    assert!(matches!(first, Outcome::Interrupted { .. }));
    // A small run learns nothing in seconds: its one validation so far is
    // rewritten as a perfect one (100 %, 1 s, which no later validation can
    // beat). Only the rule reads the validations' record.
    rewrite_header(&checkpoint_path(&done), |header| {
        let validations = header["extra"]["validations"].as_array_mut().unwrap();
        assert_eq!(validations.len(), 1);
        validations[0]["success_rate"] = serde_json::json!(1.0);
        validations[0]["median_s"] = serde_json::json!(1.0);
    });
    let Outcome::Finished(row) = resume(mjcf, &done, &options(FINAL, &stop, None)).unwrap() else {
        panic!("expected the rule to end the run")
    };
    let read_validations = |dir: &Path| -> shellflip::train::ValidationFile {
        serde_json::from_slice(&std::fs::read(dir.join("validation.json")).unwrap()).unwrap()
    };
    // Done at the validation two after the perfect one (at 6 000 env steps).
    let file = read_validations(&done);
    assert_eq!(file.validations.len(), 3);
    let at = file.done_at_env_steps.expect("stopped when done");
    assert_eq!(at, file.validations[2].env_steps);
    assert!((6_000..9_000).contains(&at), "done at {at}");
    assert_eq!(agent_of(&done, &hyper).counters.env_steps, at);
    // The directory of a finished run: eval.json of the final evaluation,
    // train.mcap completed with every validation rollout.
    let eval: serde_json::Value =
        serde_json::from_slice(&std::fs::read(done.join("eval.json")).unwrap()).unwrap();
    assert_eq!(eval, serde_json::to_value(&row).unwrap());
    let rollouts = |dir: &Path| {
        shellflip::log::read_run(&dir.join("train.mcap"))
            .unwrap()
            .traces
    };
    assert_eq!(rollouts(&done).len(), 3 * 2);
    assert!(read_validations(&plain).done_at_env_steps.is_none());

    // Resumed, it trains on to its 9 000 steps without the rule.
    let again = resume(mjcf, &done, &options(FINAL, &stop, None)).unwrap();
    assert!(matches!(again, Outcome::Finished(_)));
    let (a, b) = (agent_of(&plain, &hyper), agent_of(&done, &hyper));
    assert_eq!(a.counters, b.counters);
    assert_eq!(weight_bits(&a), weight_bits(&b));
    assert_eq!(
        std::fs::read(plain.join("eval.json")).unwrap(),
        std::fs::read(done.join("eval.json")).unwrap()
    );
    assert_eq!(rollouts(&plain), rollouts(&done));
    assert_eq!(read_validations(&done).done_at_env_steps, Some(at));
    // Now it is finished: nothing more to do.
    let err = resume(mjcf, &done, &options(FINAL, &stop, None)).unwrap_err();
    assert!(err.to_string().contains("is finished"), "{err}");
    std::fs::remove_dir_all(&plain).unwrap();
    std::fs::remove_dir_all(&done).unwrap();
}
