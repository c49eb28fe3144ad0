//! Hostile and careless input to the real binary: real files, real signals,
//! a full disk. One test (or more) per row group of `docs/reliability.md`.

use shellflip::ddpg::Agent;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const MJCF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml");
const BIN: &str = env!("CARGO_BIN_EXE_shellflip");

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shellflip-rel-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs the binary with `args`.
fn run<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 0, or the test fails with stderr.
fn ok(o: &Output) -> String {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(o));
    stdout(o)
}

/// A refusal: exit 2, one line `error: …` on stderr saying `says`, no panic.
fn refused(o: &Output, says: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(
        err.starts_with("error: ") && err.trim_end().lines().count() == 1,
        "not one line: {err:?}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(says), "expected '{says}' in: {err}");
}

/// Flags of a training run of a few seconds: tiny networks, a validation
/// every episode, two final episodes.
fn tiny(steps: u64) -> Vec<String> {
    [
        "--steps",
        &steps.to_string(),
        "--warmup-steps",
        "200",
        "--eval-every",
        "500",
        "--eval-episodes",
        "2",
        "--actor-hidden",
        "16",
        "--critic-hidden",
        "16",
        "--batch-size",
        "32",
        "--reference-episodes",
        "1",
        "--final-episodes",
        "2",
        // One-step returns, as these runs were written for: how many
        // validations an episode crosses depends on its length, so on what
        // the learner does.
        "--n-step",
        "1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// `train MJCF --out dir` with `flags`.
fn train_out(dir: &Path, flags: &[String]) -> Output {
    let mut args: Vec<std::ffi::OsString> =
        vec!["train".into(), MJCF.into(), "--out".into(), dir.into()];
    args.extend(flags.iter().map(Into::into));
    run(&args)
}

/// `train MJCF --resume dir` with `flags`.
fn train_resume(dir: &Path, flags: &[&str]) -> Output {
    let mut args: Vec<std::ffi::OsString> =
        vec!["train".into(), MJCF.into(), "--resume".into(), dir.into()];
    args.extend(flags.iter().map(Into::into));
    run(&args)
}

/// Every byte of every file in `dir`, by name.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let bytes = std::fs::read(e.path()).unwrap_or_default();
            (e.file_name().to_string_lossy().into_owned(), bytes)
        })
        .collect();
    files.sort();
    files
}

/// The online networks and counters of the run in `dir`, as raw bits.
fn weights(dir: &Path) -> (shellflip::ddpg::Counters, Vec<Vec<u32>>) {
    let config = shellflip::train::read_config(dir).unwrap();
    let (agent, _) = Agent::load(&dir.join("checkpoint.bin"), &config.hyper).unwrap();
    let mut out = Vec::new();
    for net in [&agent.actor, &agent.critic] {
        for (_, t) in net.named() {
            let t = t.detach().contiguous();
            let n = t.numel();
            let mut v = vec![0f32; n];
            t.copy_data(&mut v, n);
            out.push(v.iter().map(|x| x.to_bits()).collect());
        }
    }
    (agent.counters, out)
}

/// Waits (polling) until `path` exists; panics after a minute.
fn wait_for(path: &Path) {
    for _ in 0..6000 {
        if path.exists() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    panic!("{} never appeared", path.display());
}

/// Sends signal `sig` (e.g. "TERM", "KILL") to `pid` with kill(1).
fn signal(pid: u32, sig: &str) {
    let st = Command::new("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

// ---- 1. Output paths -------------------------------------------------------

#[test]
fn outputs_never_replace_inputs_devices_or_directories_and_follow_links() {
    let d = scratch("outputs");
    let model = d.join("robot.xml");
    std::fs::copy(MJCF, &model).unwrap();
    let original = std::fs::read(&model).unwrap();
    let m = model.to_str().unwrap();
    let eval = |log: &Path| {
        run(&[
            "eval",
            m,
            "--controller",
            "pid",
            "--episodes",
            "1",
            "--log",
            log.to_str().unwrap(),
        ])
    };
    // The model itself, and a link to it.
    refused(&eval(&model), "an input of this command");
    let link = d.join("link.mcap");
    std::os::unix::fs::symlink(&model, &link).unwrap();
    refused(&eval(&link), "an input of this command");
    // A directory, a device, a dangling link.
    refused(&eval(&d), "is a directory");
    refused(&eval(Path::new("/dev/null")), "is a device");
    let dangling = d.join("dangling.mcap");
    std::os::unix::fs::symlink(d.join("nowhere/x.mcap"), &dangling).unwrap();
    refused(&eval(&dangling), "symbolic link to a missing file");
    assert_eq!(std::fs::read(&model).unwrap(), original);
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());

    // A link to a regular file is followed: the target is written, the link stays.
    let real = d.join("real.mcap");
    std::fs::write(&real, "old").unwrap();
    let to_real = d.join("to_real.mcap");
    std::os::unix::fs::symlink(&real, &to_real).unwrap();
    ok(&eval(&to_real));
    assert!(std::fs::symlink_metadata(&to_real)
        .unwrap()
        .file_type()
        .is_symlink());
    ok(&run(&["compare", real.to_str().unwrap()]));

    // export: the run's own files and devices are refused, the checkpoint survives.
    let runs = d.join("run");
    ok(&train_out(&runs, &tiny(600)));
    let before = snapshot(&runs);
    for target in ["checkpoint.bin", "config.json", "train.mcap", "eval.json"] {
        let out = run(&[
            "export",
            runs.to_str().unwrap(),
            "--npz",
            runs.join(target).to_str().unwrap(),
        ]);
        refused(&out, "an input of this command");
    }
    refused(
        &run(&["export", runs.to_str().unwrap(), "--npz", "/dev/full"]),
        "is a device",
    );
    assert!(std::fs::metadata("/dev/full")
        .unwrap()
        .file_type()
        .is_char_device());
    // eval --policy must not log over the run's training log either.
    refused(
        &run(&[
            "eval",
            MJCF,
            "--controller",
            "ddpg",
            "--policy",
            runs.to_str().unwrap(),
            "--episodes",
            "1",
            "--log",
            runs.join("train.mcap").to_str().unwrap(),
        ]),
        "an input of this command",
    );
    assert_eq!(snapshot(&runs), before);
    let npz = d.join("actor.npz");
    ok(&run(&[
        "export",
        runs.to_str().unwrap(),
        "--npz",
        npz.to_str().unwrap(),
    ]));
    assert!(npz.is_file());
    let leftovers: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// A directory on a small filesystem: a 64 KiB tmpfs when `mount` works
/// here (root), else every run in a shell with `ulimit -f` (writes past the
/// limit fail with EFBIG; SIGXFSZ ignored).
struct FullDisk {
    dir: PathBuf,
    mounted: bool,
}

impl FullDisk {
    fn new(name: &str) -> FullDisk {
        let dir = scratch(name).join("full");
        std::fs::create_dir_all(&dir).unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
            .arg(&dir)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !mounted {
            eprintln!("mount is not allowed here: the full disk is simulated with ulimit -f");
        }
        FullDisk { dir, mounted }
    }

    /// Fills the filesystem up (tmpfs); with `ulimit`, `blocks` does it.
    fn fill(&self) {
        if self.mounted {
            let _ = std::fs::write(self.dir.join("filler"), vec![0u8; 1 << 20]);
        }
    }

    /// The binary with `args`, writing into the small filesystem (or with
    /// files limited to `blocks` × 512 bytes).
    fn run(&self, args: &[&str], blocks: u32) -> Output {
        if self.mounted {
            run(args)
        } else {
            Command::new("sh")
                .arg("-c")
                .arg(format!(
                    "ulimit -f {blocks}; trap '' XFSZ; exec \"$0\" \"$@\""
                ))
                .arg(BIN)
                .args(args)
                .output()
                .unwrap()
        }
    }

    fn cause(&self) -> &'static str {
        if self.mounted {
            "No space left on device"
        } else {
            "File too large"
        }
    }

    /// Files left in the directory besides the filler.
    fn left(&self) -> Vec<String> {
        std::fs::read_dir(&self.dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n != "filler")
            .collect()
    }
}

impl Drop for FullDisk {
    fn drop(&mut self) {
        if self.mounted {
            let _ = Command::new("umount").arg(&self.dir).status();
        }
        if let Some(parent) = self.dir.parent() {
            let _ = std::fs::remove_dir_all(parent);
        }
    }
}

#[test]
fn a_full_disk_names_file_and_cause_prints_results_and_leaves_no_temporary() {
    let full = FullDisk::new("fulldisk");
    let log = full.dir.join("p.mcap");
    // The log's start fits; its episodes (3D poses of every step) do not.
    let out = full.run(
        &[
            "eval",
            MJCF,
            "--controller",
            "pid",
            "--episodes",
            "2",
            "--log",
            log.to_str().unwrap(),
        ],
        64,
    );
    // The evaluation's results are printed although the log failed.
    assert!(stdout(&out).contains("success rate"), "{}", stdout(&out));
    refused(&out, full.cause());
    assert!(stderr(&out).contains("p.mcap"), "{}", stderr(&out));
    assert!(full.left().is_empty(), "left behind: {:?}", full.left());

    // export onto a full disk: one line naming the file, no *.tmp left.
    let d = scratch("fulldisk-run");
    let runs = d.join("run");
    ok(&train_out(&runs, &tiny(600)));
    full.fill();
    let npz = full.dir.join("actor.npz");
    let out = full.run(
        &[
            "export",
            runs.to_str().unwrap(),
            "--npz",
            npz.to_str().unwrap(),
        ],
        1,
    );
    refused(&out, "actor.npz");
    assert!(full.left().is_empty(), "left behind: {:?}", full.left());
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- 2. Resume keeps every record and the run's settings ------------------

#[test]
fn extending_a_finished_run_equals_running_it_that_long_and_keeps_every_record() {
    let d = scratch("extend");
    let (short, long) = (d.join("short"), d.join("long"));
    ok(&train_out(&short, &tiny(1200)));
    let rollouts = |dir: &Path| {
        shellflip::log::read_run(&dir.join("train.mcap"))
            .unwrap()
            .traces
    };
    let before = rollouts(&short);
    assert_eq!(before.len(), 4, "two validations of two episodes");

    // Resuming a finished run without a larger --steps: nothing to do, nothing changed.
    let snap = snapshot(&short);
    refused(&train_resume(&short, &[]), "is finished");
    // Flags that contradict config.json are refused, the directory unchanged.
    refused(
        &train_resume(&short, &["--seed", "9"]),
        "--seed 9 contradicts",
    );
    refused(
        &train_resume(&short, &["--actor-hidden", "8"]),
        "--actor-hidden 8 contradicts",
    );
    refused(
        &train_resume(&short, &["--final-episodes", "3"]),
        "contradicts",
    );
    refused(
        &train_resume(&short, &["--steps", "600"]),
        "extended, not shortened",
    );
    assert_eq!(snapshot(&short), snap);
    // Flags equal to the config are fine; a larger --steps trains on.
    ok(&train_resume(
        &short,
        &["--steps", "2500", "--seed", "0", "--actor-hidden", "16"],
    ));
    ok(&train_out(&long, &tiny(2500)));

    assert_eq!(weights(&short), weights(&long));
    assert_eq!(
        std::fs::read(short.join("eval.json")).unwrap(),
        std::fs::read(long.join("eval.json")).unwrap()
    );
    // Every validation rollout of both parts is in the log, as in the long run's.
    let after = rollouts(&short);
    assert_eq!(after.len(), 6);
    assert_eq!(after[..4], before[..]);
    assert_eq!(after, rollouts(&long));
    let json = |dir: &Path| {
        ok(&run(&[
            "compare",
            dir.join("train.mcap").to_str().unwrap(),
            "--json",
        ]))
    };
    assert_eq!(json(&short), json(&long));
    let config = shellflip::train::read_config(&short).unwrap();
    assert_eq!(config.schedule.steps, 2500);
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- 3. Lock, non-empty directories; 7. SIGTERM ---------------------------

#[test]
fn a_run_directory_in_use_is_locked_and_sigterm_checkpoints_like_ctrl_c() {
    let d = scratch("lock");
    let dir = d.join("run");
    let child = Command::new(BIN)
        .args(["train", MJCF, "--out"])
        .arg(&dir)
        .args(tiny(200_000))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&dir.join("config.json"));
    let config = std::fs::read(dir.join("config.json")).unwrap();
    // A second train into the same directory, new or resumed: one line, exit 2.
    let mut other = tiny(1000);
    other.extend(["--seed".into(), "5".into()]);
    refused(
        &train_out(&dir, &other),
        "in use by another shellflip train",
    );
    refused(
        &train_resume(&dir, &[]),
        "in use by another shellflip train",
    );
    assert_eq!(std::fs::read(dir.join("config.json")).unwrap(), config);

    // SIGTERM (as `timeout` sends it) stops at an episode end with a checkpoint.
    signal(child.id(), "TERM");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let said = stdout(&out);
    assert!(said.contains("interrupted after"), "{said}");
    let steps: u64 = said
        .split("interrupted after ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert_eq!(weights(&dir).0.env_steps, steps);
    assert!(dir.join("train.mcap").is_file() && !dir.join("train.mcap.partial").exists());
    assert!(!dir.join("eval.json").exists());
    // The lock went with the process: the run can be continued (and is still this run).
    refused(&train_out(&dir, &tiny(1000)), "already holds a run");
    refused(&train_resume(&dir, &["--seed", "5"]), "contradicts");

    // A non-empty directory without a run is refused, its files untouched.
    let mine = d.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("eval.json"), "my notes").unwrap();
    std::fs::write(mine.join("train.mcap"), "mine too").unwrap();
    let before = snapshot(&mine);
    refused(
        &train_out(&mine, &tiny(600)),
        "is not empty and holds no run",
    );
    assert_eq!(snapshot(&mine), before);
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- 7. SIGKILL before the first checkpoint -------------------------------

#[test]
fn a_run_killed_before_its_first_checkpoint_resumes_from_step_zero() {
    let d = scratch("killed");
    let (killed, fresh) = (d.join("killed"), d.join("fresh"));
    // No validation before the end: the only checkpoint is the last one.
    let flags: Vec<String> = {
        // --eval-every given twice is a clap error: drop the tiny() one.
        let mut f = tiny(2000);
        let i = f.iter().position(|s| s == "--eval-every").unwrap();
        f[i + 1] = "100000".into();
        f
    };
    let mut child = Command::new(BIN)
        .args(["train", MJCF, "--out"])
        .arg(&killed)
        .args(&flags)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&killed.join("config.json"));
    signal(child.id(), "KILL");
    child.wait().unwrap();
    assert!(
        !killed.join("checkpoint.bin").exists(),
        "the run got to its checkpoint before the kill"
    );
    // Not a dead end: a new run there points at --resume, and --resume works.
    refused(&train_out(&killed, &flags), "continue it with --resume");
    ok(&train_resume(&killed, &[]));
    ok(&train_out(&fresh, &flags));
    assert_eq!(weights(&killed), weights(&fresh));
    assert_eq!(
        std::fs::read(killed.join("eval.json")).unwrap(),
        std::fs::read(fresh.join("eval.json")).unwrap()
    );
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- 2/8. An edited config.json is noticed ---------------------------------

#[test]
fn an_edited_or_out_of_range_config_is_refused_on_resume() {
    let d = scratch("config");
    let good = d.join("good");
    // Stops at its first episode end: an interrupted run with a checkpoint.
    let mut child = Command::new(BIN)
        .args(["train", MJCF, "--out"])
        .arg(&good)
        .args(tiny(100_000))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&good.join("config.json"));
    signal(child.id(), "TERM");
    assert!(child.wait().unwrap().success());
    let text = std::fs::read_to_string(good.join("config.json")).unwrap();
    let config: serde_json::Value = serde_json::from_str(&text).unwrap();
    /// How a case edits config.json.
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "threads0",
            Box::new(|c| c["threads"] = 0.into()),
            "threads must be in 1..=256",
        ),
        (
            "threadsbig",
            Box::new(|c| c["threads"] = 1_000_000.into()),
            "threads must be in 1..=256",
        ),
        (
            "hz0",
            Box::new(|c| c["env"]["control_hz"] = 0.into()),
            "control_hz",
        ),
        (
            "final0",
            Box::new(|c| c["final_episodes"] = 0.into()),
            "final_episodes",
        ),
        (
            "buffer",
            Box::new(|c| c["hyper"]["buffer_size"] = 1_000_000_000_000u64.into()),
            "buffer_size at most 10000000",
        ),
        ("seed", Box::new(|c| c["seed"] = 9.into()), "was edited"),
        (
            "noise",
            Box::new(|c| c["env"]["reset_noise"]["roll"] = 0.3.into()),
            "was edited",
        ),
        (
            "garbage",
            Box::new(|c| *c = serde_json::json!("x")),
            "must be a JSON object of named keys, not a string",
        ),
    ];
    for (name, edit, says) in cases {
        let dir = d.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["checkpoint.bin", "train.mcap"] {
            std::fs::copy(good.join(f), dir.join(f)).unwrap();
        }
        let mut c = config.clone();
        edit(&mut c);
        std::fs::write(
            dir.join("config.json"),
            serde_json::to_string_pretty(&c).unwrap(),
        )
        .unwrap();
        let before = snapshot(&dir);
        refused(&train_resume(&dir, &[]), says);
        assert_eq!(snapshot(&dir), before, "{name}");
    }
    // eval --policy with a config.json whose network contradicts the checkpoint.
    let shaped = d.join("shaped");
    std::fs::create_dir_all(&shaped).unwrap();
    std::fs::copy(good.join("checkpoint.bin"), shaped.join("checkpoint.bin")).unwrap();
    let mut c = config.clone();
    c["hyper"]["actor_hidden"] = serde_json::json!([32, 32]);
    std::fs::write(shaped.join("config.json"), c.to_string()).unwrap();
    let policy = |dir: &Path| {
        run(&[
            "eval",
            MJCF,
            "--controller",
            "ddpg",
            "--policy",
            dir.to_str().unwrap(),
            "--episodes",
            "1",
        ])
    };
    refused(&policy(&shaped), "differ from the run's config.json");
    ok(&policy(&good));
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- 4. Every file written reads back --------------------------------------

#[test]
fn a_pushed_episode_that_goes_unstable_logs_a_file_that_reads_back() {
    let d = scratch("unstable");
    let log = d.join("p.mcap");
    let live = ok(&run(&[
        "eval",
        MJCF,
        "--controller",
        "pid",
        "--episodes",
        "3",
        "--push",
        "5000",
        "--log",
        log.to_str().unwrap(),
        "--json",
    ]));
    let row: serde_json::Value = serde_json::from_str(&live).unwrap();
    assert!(row["unstable_episodes"].as_u64().unwrap() >= 1, "{row}");
    let back = ok(&run(&["compare", log.to_str().unwrap(), "--json"]));
    assert_eq!(back.trim(), format!("{{\"runs\":[{}]}}", live.trim()));
    // The unstable events lie at the end of their episodes, after their states.
    let run = shellflip::log::read_run(&log).unwrap();
    for t in run.traces.iter().filter(|t| t.unstable()) {
        let end = t.events.last().unwrap().t();
        assert!(end > t.samples.last().unwrap().t, "episode {}", t.episode);
        assert!(end > 1.0, "the push starts at 1 s; unstable at {end}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- 5. No panics: closed or full stdout, bad models, absurd counts -------

#[test]
fn a_closed_or_full_stdout_is_quiet_or_one_line() {
    // A reader that went away (`inspect | true`): no panic, no message.
    let mut child = Command::new(BIN)
        .args(["inspect", MJCF])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(stderr(&out), "", "quiet on a closed pipe");
    assert_eq!(out.status.code(), Some(141));
    // Stdout on a full device: one line, exit 2.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = Command::new(BIN)
        .args(["inspect", MJCF])
        .stdout(full)
        .output()
        .unwrap();
    refused(&out, "cannot write to stdout: No space left on device");
}

#[test]
fn bad_models_and_absurd_numbers_are_one_line_errors() {
    let d = scratch("numbers");
    let xml = std::fs::read_to_string(MJCF).unwrap();
    let variant = |name: &str, from: &str, to: &str| {
        assert!(xml.contains(from), "{from}");
        let p = d.join(name);
        std::fs::write(&p, xml.replace(from, to)).unwrap();
        p
    };
    let gyro = r#"<gyro name="body_gyro" site="imu"/>"#;
    let cases = [
        (
            variant(
                "gyro1d.xml",
                gyro,
                r#"<jointpos name="body_gyro" joint="hip_fl"/>"#,
            ),
            "sensor 'body_gyro' must be a gyro (3 values), it is a sensor of another type with 1 value",
        ),
        (
            variant("dt0.xml", r#"timestep="0.002""#, r#"timestep="0""#),
            "timestep 0 s is outside",
        ),
        (
            variant("dt1e9.xml", r#"timestep="0.002""#, r#"timestep="1e-9""#),
            "timestep 0.000000001 s is outside",
        ),
        (d.clone(), "is a directory"),
    ];
    for (path, says) in &cases {
        for cmd in ["inspect", "bench"] {
            let o = run(&[cmd, path.to_str().unwrap()]);
            if *says == "timestep 0.000000001 s is outside" {
                // MuJoCo prints 1e-9 as it likes; the range is what matters.
                refused(&o, "is outside [0.0001, 0.05] s");
            } else {
                refused(&o, says);
            }
        }
    }
    let out = d.join("never");
    let m = MJCF;
    let counts: [(&[&str], &str); 9] = [
        (
            &[
                "eval",
                m,
                "--controller",
                "pid",
                "--episodes",
                "1000000000000",
            ],
            "--episodes must be at least 1 and at most 10000",
        ),
        (
            &["eval", m, "--controller", "pid", "--threads", "100000"],
            "--threads must be in 1..=256",
        ),
        (
            &["eval", m, "--controller", "pid", "--threads", "0"],
            "--threads must be in 1..=256",
        ),
        (
            &["eval", m, "--controller", "pid", "--push", "10@25"],
            "never acts",
        ),
        (
            &["eval", m, "--controller", "pid", "--push", "1e9"],
            "at most 100000 N",
        ),
        (
            &[
                "train",
                m,
                "--out",
                out.to_str().unwrap(),
                "--threads",
                "100000",
            ],
            "--threads must be in 1..=256",
        ),
        (
            &[
                "train",
                m,
                "--out",
                out.to_str().unwrap(),
                "--buffer-size",
                "1000000000000",
            ],
            "--buffer-size at most",
        ),
        (
            &[
                "train",
                m,
                "--out",
                out.to_str().unwrap(),
                "--final-episodes",
                "0",
            ],
            "1 to 10000 episodes",
        ),
        (
            &[
                "train",
                m,
                "--out",
                out.to_str().unwrap(),
                "--actor-hidden",
                "100000",
            ],
            "at most 4096 units",
        ),
    ];
    for (args, says) in counts {
        refused(&run(args), says);
    }
    assert!(!out.exists(), "nothing created by a refused train");
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- 6. No hangs: bounded reads --------------------------------------------

#[test]
fn compare_refuses_devices_directories_and_huge_chunks_at_once() {
    refused(&run(&["compare", "/dev/zero"]), "it is a device");
    refused(&run(&["compare", "/tmp"]), "it is a directory");
    // An MCAP file whose one chunk claims 2^40 bytes uncompressed: refused, not allocated.
    let d = scratch("chunk");
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.push(0x06); // chunk opcode
    let mut body = Vec::new();
    body.extend_from_slice(&0u64.to_le_bytes()); // message start
    body.extend_from_slice(&0u64.to_le_bytes()); // message end
    body.extend_from_slice(&(1u64 << 40).to_le_bytes()); // uncompressed size
    body.extend_from_slice(&0u32.to_le_bytes()); // crc
    body.extend_from_slice(&4u32.to_le_bytes());
    body.extend_from_slice(b"zstd");
    body.extend_from_slice(&16u64.to_le_bytes());
    body.extend_from_slice(&[0x28, 0xb5, 0x2f, 0xfd, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&body);
    let path = d.join("huge.mcap");
    std::fs::write(&path, &bytes).unwrap();
    refused(&run(&["compare", path.to_str().unwrap()]), "");
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- 8. Smaller ones --------------------------------------------------------

#[test]
fn argument_errors_are_one_line_and_cut_files_are_named() {
    refused(
        &run(&["eval", MJCF, "--controler", "pid"]),
        "a similar argument exists: '--controller'",
    );
    refused(
        &run(&["eval", MJCF]),
        "required arguments were not provided: --controller",
    );
    refused(
        &run(&["eval", MJCF, "--controller", "pid", "--episodes", "-3"]),
        "'-3'",
    );
    refused(&run(&["frobnicate"]), "unrecognized subcommand");
    assert_eq!(run(&["--help"]).status.code(), Some(0));
    refused(&run(&["inspect", "/nonexistent/robot.xml"]), "no such file");

    // compare --json names a file cut short, on stdout and stderr.
    let d = scratch("cut");
    let log = d.join("s.mcap");
    ok(&run(&[
        "eval",
        MJCF,
        "--controller",
        "swing",
        "--episodes",
        "2",
        "--log",
        log.to_str().unwrap(),
    ]));
    let bytes = std::fs::read(&log).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 1]).unwrap();
    let out = run(&["compare", cut.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&ok(&out)).unwrap();
    assert_eq!(v["cut_short"], serde_json::json!([cut.to_str().unwrap()]));
    assert!(stderr(&out).contains("is cut short"), "{}", stderr(&out));
    let whole: serde_json::Value =
        serde_json::from_str(&ok(&run(&["compare", log.to_str().unwrap(), "--json"]))).unwrap();
    assert!(whole.get("cut_short").is_none());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn every_file_eval_reads_is_an_input_and_a_planted_partial_is_never_followed() {
    let dir = scratch("inputs26");
    let m = dir.join("robot.xml");
    std::fs::copy(MJCF, &m).unwrap();
    let eval = |extra: &[&Path]| {
        let mut a: Vec<std::ffi::OsString> = ["eval", "--controller", "pid", "--episodes", "1"]
            .iter()
            .map(Into::into)
            .collect();
        a.push(m.clone().into());
        let mut it = extra.iter();
        while let (Some(flag), Some(value)) = (it.next(), it.next()) {
            a.push(flag.into());
            a.push(value.into());
        }
        run(&a)
    };
    // The ranges file and the terrain file are inputs of `eval --log`.
    let ranges = dir.join("r.json");
    std::fs::write(&ranges, "{}").unwrap();
    let terrain = dir.join("t.json");
    std::fs::write(&terrain, "{}").unwrap();
    for (flag, file) in [("--randomization", &ranges), ("--terrain", &terrain)] {
        let out = eval(&[Path::new(flag), file, Path::new("--log"), file]);
        refused(&out, "an input of this command; it would be destroyed");
        assert_eq!(std::fs::read_to_string(file).unwrap(), "{}");
    }
    // A pre-existing `X.partial` symlink is removed, never written through.
    let victim = dir.join("victim");
    std::fs::write(&victim, "precious").unwrap();
    let log = dir.join("x.mcap");
    std::os::unix::fs::symlink(&victim, dir.join("x.mcap.partial")).unwrap();
    ok(&eval(&[Path::new("--log"), &log]));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    let meta = std::fs::symlink_metadata(&log).unwrap();
    assert!(meta.is_file(), "the log is a file of its own, not the link");
    assert!(!dir.join("x.mcap.partial").exists());
    // A `[[lo, hi]]` array is not read as ranges by position.
    std::fs::write(&ranges, "[[3.5, 3.5]]").unwrap();
    refused(
        &eval(&[Path::new("--randomization"), &ranges]),
        "must be a JSON object of named keys, not an array",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn optimum_tune_and_the_worst_case_search_are_bounded_and_print_safely() {
    for (args, says) in [
        (
            vec!["optimum", MJCF, "--iterations", "1000000000000000"],
            "--iterations must be in 1..=10000",
        ),
        (
            vec!["optimum", MJCF, "--iterations", "18446744073709551615"],
            "--iterations must be in 1..=10000",
        ),
        (
            vec!["optimum", MJCF, "--threads", "100000"],
            "--threads must be in 1..=256",
        ),
        (
            vec!["tune", MJCF, "--episodes", "1000000000000"],
            "--episodes must be in 1..=10000",
        ),
        (
            vec!["tune", MJCF, "--threads", "0"],
            "--threads must be in 1..=256",
        ),
        (
            vec![
                "eval",
                MJCF,
                "--controller",
                "pid",
                "--tolerance",
                "worst",
                "--tolerance-step",
                "1e-12",
            ],
            "--tolerance-step must be at least 0.01 s",
        ),
        (
            vec!["bench", MJCF, "--live-steps", "3000000000"],
            "--live-steps must be at most 1000000000",
        ),
        (
            vec!["train", MJCF, "--action-rate-penalty", "1e30"],
            "--action-rate-penalty must be from 0 to 1000000",
        ),
    ] {
        refused(&run(&args), says);
    }
    let small_tune = [
        "tune",
        MJCF,
        "--episodes",
        "1",
        "--kick-at",
        "0.3",
        "--min-switch",
        "0.2",
        "--fold-hold",
        "0",
        "--push-rate",
        "1",
        "--threads",
        "1",
    ];
    let small_optimum = [
        "optimum",
        MJCF,
        "--population",
        "5",
        "--iterations",
        "1",
        "--threads",
        "1",
    ];
    for args in [&small_tune[..], &small_optimum[..]] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = Command::new(BIN).args(args).stdout(full).output().unwrap();
        refused(&out, "cannot write to stdout: No space left on device");
        let mut child = Command::new(BIN)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        assert_eq!(stderr(&out), "", "quiet on a closed pipe");
        assert_eq!(out.status.code(), Some(141));
    }
}

#[test]
fn resume_refuses_a_lost_log_and_never_splices_a_stray_eval_log() {
    let dir = scratch("resume26");
    let base = dir.join("base");
    ok(&train_out(&base, &tiny(1200)));
    let copy = |name: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        for (f, bytes) in snapshot(&base) {
            std::fs::write(d.join(f), bytes).unwrap();
        }
        d
    };
    let log = std::fs::read(base.join("train.mcap")).unwrap();
    for (name, damage) in [
        ("deleted", None),
        ("garbage", Some(vec![0x5a; 5000])),
        ("cut", Some(log[..3000].to_vec())),
    ] {
        let d = copy(name);
        match damage {
            None => std::fs::remove_file(d.join("train.mcap")).unwrap(),
            Some(b) => std::fs::write(d.join("train.mcap"), b).unwrap(),
        }
        let before = snapshot(&d);
        refused(
            &train_resume(&d, &["--steps", "1800"]),
            "validation rollouts the checkpoint has seen (deleted, damaged or cut)",
        );
        assert_eq!(snapshot(&d), before, "{name}: nothing changes");
    }
    // A killed `eval --log RUN/train.mcap` leaves a `.partial` of ddpg
    // episodes: it is not the run's log and is never copied into it.
    let stray = copy("stray");
    let eval_log = dir.join("eval.mcap");
    ok(&run(&[
        "eval".as_ref(),
        MJCF.as_ref(),
        "--controller".as_ref(),
        "ddpg".as_ref(),
        "--policy".as_ref(),
        base.as_os_str(),
        "--episodes".as_ref(),
        "3".as_ref(),
        "--log".as_ref(),
        eval_log.as_os_str(),
    ]));
    std::fs::copy(&eval_log, stray.join("train.mcap.partial")).unwrap();
    let clean = copy("clean");
    ok(&train_resume(&stray, &["--steps", "1800"]));
    ok(&train_resume(&clean, &["--steps", "1800"]));
    assert_eq!(
        std::fs::read(stray.join("train.mcap")).unwrap(),
        std::fs::read(clean.join("train.mcap")).unwrap(),
        "the stray eval log is not spliced in"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_named_pipe_without_a_writer_is_read_at_once() {
    let dir = scratch("fifo26");
    let fifo = dir.join("p.mcap");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let start = std::time::Instant::now();
    refused(
        &run(&["compare".as_ref(), fifo.as_os_str()]),
        "not an MCAP file",
    );
    assert!(start.elapsed() < std::time::Duration::from_secs(10));
    let _ = std::fs::remove_dir_all(&dir);
}
