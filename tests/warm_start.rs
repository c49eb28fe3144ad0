//! Warm starts (`train --init-from`) with real MuJoCo, real libtorch and real
//! files: a run fine-tuned from another begins with the source's networks,
//! records its source, resumes exactly and repeats itself from the same seed;
//! the source is never written; a source it cannot use is refused in one line.

use shellflip::ddpg::{actor_tensors, Agent, Hyper, Net};
use shellflip::env::ActionMode;
use shellflip::error::ErrorKind;
use shellflip::train::{
    checkpoint_path, read_config, resume, start, start_from, Outcome, Schedule,
};
use std::path::Path;
use std::process::Command;
use std::sync::atomic::AtomicBool;
use tch::Tensor;

const MJCF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml");
/// Episodes of every run's final evaluation.
const FINAL: usize = 2;

#[path = "common/runs.rs"]
mod runs;
use runs::{options, scratch, short, small, snapshot};
const BIN: &str = env!("CARGO_BIN_EXE_shellflip");

/// A tensor's numbers as raw bits.
fn bits(t: &Tensor) -> Vec<u32> {
    let t = t.detach().contiguous();
    let n = t.numel();
    let mut v = vec![0f32; n];
    t.copy_data(&mut v, n);
    v.iter().map(|x| x.to_bits()).collect()
}

/// Every tensor of a network, by name, as raw bits.
fn net_bits(net: &Net) -> Vec<(String, Vec<u32>)> {
    net.named()
        .iter()
        .map(|(n, t)| (n.clone(), bits(t)))
        .collect()
}

/// The run's agent as its checkpoint holds it.
fn agent_of(dir: &Path) -> Agent {
    Agent::load(&checkpoint_path(dir), &small()).unwrap().0
}

#[test]
fn a_warm_start_begins_with_the_source_networks_and_repeats_itself() {
    let stop = AtomicBool::new(false);
    let mjcf = Path::new(MJCF);
    let source = scratch("warm", "source");
    start(
        mjcf,
        &source,
        1,
        1,
        small(),
        short(2_500),
        &options(FINAL, &stop, None),
    )
    .unwrap();
    let before = snapshot(&source);
    let source_agent = agent_of(&source);
    // The source's policy: its best validated actor (it validated at 2 000).
    let policy: Vec<_> = actor_tensors(&checkpoint_path(&source))
        .unwrap()
        .into_iter()
        .filter(|(n, _)| n != "bn.eps")
        .map(|(n, t)| (n, bits(&t)))
        .collect();
    assert_ne!(
        policy,
        net_bits(&source_agent.actor),
        "the test needs best ≠ last"
    );

    // Stopped before its first step: the new run's networks are the source's.
    let warm = scratch("warm", "warm");
    let stopped = start_from(
        mjcf,
        &warm,
        Some(&source),
        7,
        1,
        small(),
        short(3_000),
        &options(FINAL, &stop, Some(0)),
    )
    .unwrap();
    assert_eq!(stopped, Outcome::Interrupted { env_steps: 0 });
    let first = agent_of(&warm);
    assert_eq!(net_bits(&first.actor), policy);
    assert_eq!(net_bits(&first.critic), net_bits(&source_agent.critic));
    assert_eq!(first.counters.env_steps, 0);
    let init = read_config(&warm).unwrap().init_from.unwrap();
    assert_eq!(init.run, std::fs::canonicalize(&source).unwrap());
    assert_eq!(init.checkpoint.actor, "best_actor");
    assert_eq!(
        init.checkpoint.checkpoint_sha256,
        shellflip::rundir::sha256_hex(&std::fs::read(checkpoint_path(&source)).unwrap())
    );

    // Resumed to its end, it is the run made in one go from the same seed.
    let outcome = resume(mjcf, &warm, &options(FINAL, &stop, None)).unwrap();
    assert!(matches!(outcome, Outcome::Finished(_)));
    let again = scratch("warm", "again");
    let args = (small(), short(3_000));
    let opts = options(FINAL, &stop, None);
    start_from(mjcf, &again, Some(&source), 7, 1, args.0, args.1, &opts).unwrap();
    let (a, b) = (agent_of(&warm), agent_of(&again));
    assert_eq!(net_bits(&a.actor), net_bits(&b.actor));
    assert_eq!(net_bits(&a.critic), net_bits(&b.critic));
    assert_ne!(net_bits(&a.actor), policy, "the warm run trained");
    assert_eq!(snapshot(&source), before, "the source run was written");

    // A run with no checkpoint of its own yet starts from the recorded file
    // again, and refuses it once it has changed.
    let fresh = scratch("warm", "fresh");
    std::fs::create_dir_all(&fresh).unwrap();
    std::fs::copy(warm.join("config.json"), fresh.join("config.json")).unwrap();
    resume(mjcf, &fresh, &options(FINAL, &stop, Some(0))).unwrap();
    assert_eq!(net_bits(&agent_of(&fresh).actor), policy);
    std::fs::remove_file(checkpoint_path(&fresh)).unwrap();
    std::fs::copy(checkpoint_path(&warm), checkpoint_path(&source)).unwrap();
    let err = resume(mjcf, &fresh, &options(FINAL, &stop, None)).unwrap_err();
    assert!(err.to_string().contains("has changed"), "{err}");
    assert!(!checkpoint_path(&fresh).exists());
    for d in [&source, &warm, &again, &fresh] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn a_source_a_warm_start_cannot_use_is_refused_in_one_line() {
    let stop = AtomicBool::new(false);
    let mjcf = Path::new(MJCF);
    let new = |name: &str| scratch("warm", name);
    let warm_into = |src: &Path, out: &Path| {
        let (h, s) = (small(), short(3_000));
        start_from(
            mjcf,
            out,
            Some(src),
            0,
            1,
            h,
            s,
            &options(FINAL, &stop, None),
        )
        .unwrap_err()
    };
    let refused = |err: shellflip::error::Error, out: &Path, kind: ErrorKind, says: &str| {
        let s = err.to_string();
        assert!(!s.contains('\n') && s.contains(says), "{s:?}");
        assert_eq!(err.kind(), kind, "{s}");
        assert!(!out.exists(), "{s}: the new run's directory was made");
    };

    // No run, or a run without a checkpoint.
    let missing = new("missing");
    let empty = new("empty");
    std::fs::create_dir_all(&empty).unwrap();
    for src in [&missing, &empty] {
        let out = new("out");
        refused(
            warm_into(src, &out),
            &out,
            ErrorKind::Other,
            "holds no checkpoint",
        );
    }

    // Networks of other widths, and of the joints action mode.
    let once = options(FINAL, &stop, Some(1));
    let narrow = new("narrow");
    let hyper = Hyper {
        actor_hidden: vec![16],
        ..small()
    };
    start(mjcf, &narrow, 1, 1, hyper, short(600), &once).unwrap();
    let joints = new("joints");
    let schedule = Schedule {
        action: ActionMode::Joints,
        ..short(600)
    };
    start(mjcf, &joints, 1, 1, small(), schedule, &once).unwrap();
    for src in [&narrow, &joints] {
        let before = snapshot(src);
        let out = new("out");
        let mismatch = ErrorKind::CheckpointMismatch;
        refused(warm_into(src, &out), &out, mismatch, "are not this run's");
        assert_eq!(snapshot(src), before);
    }

    // The binary: `error: …` on one line, exit code 2; likewise a resume
    // whose --init-from is not the run's.
    let out = new("out");
    let small_flags = ["--actor-hidden", "32,32", "--critic-hidden", "64,64"];
    for src in [&missing, &empty, &narrow, &joints] {
        let run = Command::new(BIN)
            .args(["train", MJCF, "--steps", "600", "--init-from"])
            .arg(src)
            .args(small_flags)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{err}");
        assert!(
            err.starts_with("error: ") && err.trim_end().lines().count() == 1,
            "{err:?}"
        );
        assert!(!out.exists());
    }
    let run = Command::new(BIN)
        .args(["train", MJCF, "--resume"])
        .arg(&narrow)
        .arg("--init-from")
        .arg(&joints)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--init-from") && err.contains("contradicts"),
        "{err}"
    );
    for d in [&empty, &narrow, &joints] {
        std::fs::remove_dir_all(d).unwrap();
    }
}
