//! Generated hostile input: the test walks `shellflip`'s clap command tree
//! ([`shellflip::cli::command`]) and feeds every numeric flag of every
//! command 0, −1, NaN, ±inf, 1e308, u64::MAX and a huge count, and every path
//! argument (flags and positionals) an input of the command, two devices, a
//! directory, a named pipe with no writer, a dangling link and a path in a
//! read-only directory. Each case runs the real binary (a tiny workload
//! besides the value under test) under an address-space limit and a
//! deadline, and must: exit 0 or 2, with one `error: …` line on stderr when
//! it fails; never panic, abort or print a backtrace; change no input
//! (hashed before and after); leave the devices devices. A new flag or
//! command is covered by being in the tree: nobody has to add it here.
//!
//! A value clap's own parser refuses (`--episodes=NaN`: not a count) is
//! refused before any of the program runs, by the one function that prints
//! clap's errors: such cases are parsed in this process by the very command
//! tree, and only the first of each command is run as a process (its one
//! line checked like any other). Every other case runs the binary.
//!
//! Every check of a value comes before the work it bounds, so a case that
//! has not been refused within the deadline (a few seconds) was accepted and
//! is at work: it is stopped there and counted as "accepted, cut", provided
//! it printed no error, no panic and did not exceed its memory until then
//! (`--steps 1000000000` is within the bounds and would train for days). A
//! named pipe with no writer is never a usable file, so those cases must end
//! by the deadline (no hang in `open`).

use sha2::{Digest, Sha256};
use std::any::TypeId;
use std::collections::BTreeMap;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const MJCF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml");
const BIN: &str = env!("CARGO_BIN_EXE_shellflip");

/// The values every numeric flag gets.
const VALUES: [&str; 8] = [
    "0",
    "-1",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "18446744073709551615",
    "1000000000000",
];

/// The kinds of path every path argument gets.
const KINDS: [&str; 7] = [
    "input",
    "/dev/null",
    "/dev/full",
    "dir",
    "fifo",
    "dangling",
    "ro-dir",
];

/// Address space of one case (bytes): far above what a tiny run maps
/// (libtorch, MuJoCo, OSMesa), far below an unbounded allocation.
const MEMORY: u64 = 6 << 30;
/// Wall time of one case before it is stopped (a tiny run or a refusal
/// takes a second or so).
const DEADLINE: Duration = Duration::from_secs(5);
/// Cases run at once.
const WORKERS: usize = 2;

/// The argument types that are numbers (or numbers with a unit or a list).
fn numeric_types() -> [TypeId; 10] {
    [
        TypeId::of::<usize>(),
        TypeId::of::<u64>(),
        TypeId::of::<u32>(),
        TypeId::of::<u16>(),
        TypeId::of::<i64>(),
        TypeId::of::<i32>(),
        TypeId::of::<f64>(),
        TypeId::of::<f32>(),
        TypeId::of::<shellflip::env::Push>(),
        TypeId::of::<[f64; 2]>(),
    ]
}

/// Fixtures every case reads: the model, a small log and a tiny run.
struct Fixtures {
    dir: PathBuf,
    mjcf: PathBuf,
    log: PathBuf,
    run: PathBuf,
}

impl Fixtures {
    fn make() -> Fixtures {
        let dir = std::env::temp_dir().join(format!("shellflip-adv-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mjcf = dir.join("robot.xml");
        std::fs::copy(MJCF, &mjcf).unwrap();
        let log = dir.join("pid.mcap");
        let run = dir.join("run");
        let ok = |args: &[&str]| {
            let o = Command::new(BIN).args(args).output().unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        };
        let (m, l, r) = (
            mjcf.to_str().unwrap(),
            log.to_str().unwrap(),
            run.to_str().unwrap(),
        );
        ok(&[
            "eval",
            m,
            "--controller",
            "pid",
            "--episodes",
            "1",
            "--threads",
            "1",
            "--log",
            l,
        ]);
        let mut train = vec!["train", m, "--out", r];
        train.extend(TINY_TRAIN);
        ok(&train);
        std::fs::create_dir(dir.join("dir")).unwrap();
        let fifo = dir.join("fifo");
        assert!(Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
        std::os::unix::fs::symlink(dir.join("nothing-here"), dir.join("dangling")).unwrap();
        let ro = dir.join("ro-dir");
        std::fs::create_dir(&ro).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        Fixtures {
            dir,
            mjcf,
            log,
            run,
        }
    }

    /// The path of kind `kind` for a case (an input: `input`).
    fn path(&self, kind: &str, input: &Path) -> PathBuf {
        match kind {
            "input" => input.to_path_buf(),
            "ro-dir" => self.dir.join("ro-dir").join("new"),
            k if k.starts_with('/') => PathBuf::from(k),
            k => self.dir.join(k),
        }
    }

    /// SHA-256 of every fixture file, by path: what no case may change.
    fn hashes(&self) -> BTreeMap<PathBuf, Vec<u8>> {
        let mut files = vec![self.mjcf.clone(), self.log.clone()];
        for e in std::fs::read_dir(&self.run).unwrap() {
            files.push(e.unwrap().path());
        }
        files
            .into_iter()
            .map(|p| {
                let bytes = std::fs::read(&p).unwrap_or_default();
                (p, Sha256::digest(&bytes).to_vec())
            })
            .collect()
    }
}

/// Flags of a training run of a second or two.
const TINY_TRAIN: [&str; 22] = [
    "--steps",
    "300",
    "--warmup-steps",
    "100",
    "--eval-every",
    "300",
    "--eval-episodes",
    "1",
    "--actor-hidden",
    "8",
    "--critic-hidden",
    "8",
    "--batch-size",
    "16",
    "--reference-episodes",
    "1",
    "--final-episodes",
    "1",
    "--n-step",
    "1",
    "--threads",
    "1",
];

/// `OUT` in a command's base arguments: a fresh output path in the case's directory.
const OUT: &str = "{out}";

/// A command's arguments besides the one under test: (argument id, values),
/// each small enough that a run takes a second or two.
fn base(command: &str, fx: &Fixtures) -> Vec<(String, Vec<String>)> {
    let s = |v: &str| v.to_string();
    let m = fx.mjcf.display().to_string();
    let pairs = |flags: &[&str]| -> Vec<(String, Vec<String>)> {
        flags
            .chunks(2)
            .map(|p| {
                (
                    p[0].trim_start_matches("--").replace('-', "_"),
                    vec![s(p[1])],
                )
            })
            .collect()
    };
    let mut args = match command {
        "inspect" => vec![(s("mjcf"), vec![m])],
        "train" => {
            let mut a = vec![(s("mjcf"), vec![m]), (s("out"), vec![s(OUT)])];
            a.extend(pairs(&TINY_TRAIN));
            a
        }
        "eval" => {
            let mut a = vec![(s("mjcf"), vec![m])];
            a.extend(pairs(&[
                "--controller",
                "pid",
                "--episodes",
                "1",
                "--threads",
                "1",
            ]));
            a
        }
        "compare" => vec![(s("files"), vec![fx.log.display().to_string()])],
        "export" => vec![
            (s("dir"), vec![fx.run.display().to_string()]),
            (s("npz"), vec![format!("{OUT}.npz")]),
        ],
        "optimum" => {
            let mut a = vec![(s("mjcf"), vec![m])];
            a.extend(pairs(&[
                "--population",
                "5",
                "--iterations",
                "1",
                "--threads",
                "1",
            ]));
            a
        }
        "tune" => {
            let mut a = vec![(s("mjcf"), vec![m])];
            a.extend(pairs(&[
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
            ]));
            a
        }
        "bench" => {
            let mut a = vec![(s("mjcf"), vec![m])];
            a.extend(pairs(&[
                "--steps",
                "1000",
                "--log-episodes",
                "1",
                "--train-steps",
                "20",
                "--live-steps",
                "20",
                "--live-reps",
                "1",
                "--threads",
                "1",
            ]));
            a
        }
        "render" => {
            let mut a = vec![
                (s("inputs"), vec![fx.log.display().to_string()]),
                (s("out"), vec![format!("{OUT}.gif")]),
            ];
            a.extend(pairs(&["--width", "32", "--height", "32", "--fps", "1"]));
            a
        }
        other => {
            panic!("no base arguments for the new command `{other}`: add a tiny workload here")
        }
    };
    args.retain(|(id, _)| !id.is_empty());
    args
}

/// One invocation.
struct Case {
    label: String,
    argv: Vec<String>,
    /// A named pipe with no writer: the case must end by the deadline.
    must_end: bool,
}

/// The command line of `command` with `base`, `arg` set to `values`.
fn argv(
    cmd: &clap::Command,
    base: &[(String, Vec<String>)],
    arg: &str,
    values: Vec<String>,
) -> Vec<String> {
    let mut set: Vec<(String, Vec<String>)> = base.to_vec();
    match set.iter_mut().find(|(id, _)| id == arg) {
        Some(slot) => slot.1 = values,
        None => set.push((arg.to_string(), values)),
    }
    let mut out = vec![cmd.get_name().to_string()];
    for (id, vals) in &set {
        let a = cmd
            .get_arguments()
            .find(|a| a.get_id().as_str() == id)
            .unwrap_or_else(|| panic!("{} has no argument {id}", cmd.get_name()));
        if a.is_positional() {
            out.extend(vals.iter().cloned());
        } else {
            let long = a.get_long().unwrap();
            // `--flag=-1`: the value reaches the flag's parser, not clap's
            // reading of `-1` as a flag of its own.
            out.extend(vals.iter().map(|v| format!("--{long}={v}")));
        }
    }
    out
}

/// What happened to one case.
enum Outcome {
    Exited,
    Cut,
}

/// Runs `case` in `dir`; an error says what broke.
fn run_case(case: &Case, dir: &Path, fx: &Fixtures) -> Result<Outcome, String> {
    std::fs::create_dir_all(dir).unwrap();
    let out = dir.join("out");
    let argv: Vec<String> = case
        .argv
        .iter()
        .map(|a| a.replace(OUT, out.to_str().unwrap()))
        .collect();
    let before = fx.hashes();
    let (so, se) = (dir.join("stdout"), dir.join("stderr"));
    let mut child = Command::new("prlimit")
        .arg(format!("--as={MEMORY}"))
        .arg("--")
        .arg(BIN)
        .args(&argv)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&so).unwrap())
        .stderr(std::fs::File::create(&se).unwrap())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > DEADLINE {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let err = std::fs::read_to_string(&se).unwrap_or_default();
    let shown = format!("`shellflip {}`", argv.join(" "));
    for bad in [
        "panicked",
        "stack backtrace",
        "memory allocation",
        "RUST_BACKTRACE",
    ] {
        if err.contains(bad) {
            return Err(format!("{shown}: {bad}: {err}"));
        }
    }
    if fx.hashes() != before {
        return Err(format!("{shown} changed an input"));
    }
    for dev in ["/dev/null", "/dev/full"] {
        let t = std::fs::metadata(dev).unwrap().file_type();
        if !t.is_char_device() {
            return Err(format!("{shown} replaced {dev}"));
        }
    }
    let Some(status) = status else {
        if case.must_end {
            return Err(format!(
                "{shown}: still running after {DEADLINE:?} (a hang)"
            ));
        }
        if err.lines().any(|l| l.starts_with("error")) {
            return Err(format!("{shown}: an error and no exit: {err}"));
        }
        return Ok(Outcome::Cut);
    };
    match status.code() {
        Some(0) => Ok(Outcome::Exited),
        Some(2) => {
            let lines: Vec<&str> = err.trim_end().lines().collect();
            match lines[..] {
                [line] if line.starts_with("error: ") => Ok(Outcome::Exited),
                _ => Err(format!(
                    "{shown}: exit 2 without one `error:` line: {err:?}"
                )),
            }
        }
        other => Err(format!("{shown}: exit {other:?}: {err}")),
    }
}

#[test]
fn every_numeric_and_path_argument_of_every_command_is_refused_in_one_line_or_run() {
    let fx = Fixtures::make();
    let tree = shellflip::cli::command();
    let mut cases = Vec::new();
    let mut in_process = 0;
    let mut counts = BTreeMap::new();
    let mut uncovered = Vec::new();
    for cmd in tree.get_subcommands() {
        let name = cmd.get_name().to_string();
        let base = base(&name, &fx);
        // An input of this command, for the "input" kind.
        let input = match name.as_str() {
            "compare" | "render" => fx.log.clone(),
            "export" => fx.run.join("checkpoint.bin"),
            _ => fx.mjcf.clone(),
        };
        let (mut numbers, mut paths) = (0, 0);
        let mut clap_run = false;
        // Keeps `case` for the binary unless clap's parser refuses it and
        // one such case of this command already runs.
        let mut add = |case: Case| {
            let words = std::iter::once("shellflip".to_string()).chain(case.argv.clone());
            if tree.clone().try_get_matches_from(words).is_err() {
                if clap_run {
                    in_process += 1;
                    return;
                }
                clap_run = true;
            }
            cases.push(case);
        };
        for arg in cmd.get_arguments() {
            let id = arg.get_id().as_str();
            if id == "help" || id == "version" {
                continue;
            }
            let ty = arg.get_value_parser().type_id();
            let takes_value = arg.get_num_args().is_none_or(|n| n.max_values() > 0)
                && !matches!(
                    arg.get_action(),
                    clap::ArgAction::SetTrue | clap::ArgAction::SetFalse
                );
            let number_like = arg
                .get_default_values()
                .first()
                .and_then(|d| d.to_str())
                .is_some_and(|d| d.split(',').all(|v| v.trim().parse::<f64>().is_ok()));
            if ty == TypeId::of::<PathBuf>() {
                paths += 1;
                for kind in KINDS {
                    let path = fx.path(kind, &input);
                    add(Case {
                        label: format!("{name} {id} {kind}"),
                        argv: argv(cmd, &base, id, vec![path.display().to_string()]),
                        must_end: kind == "fifo",
                    });
                }
            } else if takes_value
                && arg.get_possible_values().is_empty()
                && (numeric_types().iter().any(|&t| ty == t) || number_like)
            {
                numbers += 1;
                for v in VALUES {
                    add(Case {
                        label: format!("{name} {id} {v}"),
                        argv: argv(cmd, &base, id, vec![v.to_string()]),
                        must_end: false,
                    });
                }
            } else if takes_value && arg.get_possible_values().is_empty() {
                uncovered.push(format!("{name} {id}"));
            }
        }
        counts.insert(name, (numbers, paths));
    }
    let queue = Mutex::new(cases.iter().enumerate());
    let failures = Mutex::new(Vec::new());
    let cut = Mutex::new(Vec::new());
    let done = AtomicUsize::new(0);
    let started = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..WORKERS {
            s.spawn(|| loop {
                let Some((i, case)) = queue.lock().unwrap().next() else {
                    return;
                };
                let dir = fx.dir.join(format!("case-{i}"));
                match run_case(case, &dir, &fx) {
                    Ok(Outcome::Exited) => {}
                    Ok(Outcome::Cut) => cut.lock().unwrap().push(case.label.clone()),
                    Err(e) => failures.lock().unwrap().push(e),
                }
                let _ = std::fs::remove_dir_all(&dir);
                done.fetch_add(1, Ordering::Relaxed);
            });
        }
    });
    let (numbers, paths): (usize, usize) = counts
        .values()
        .fold((0, 0), |(n, p), (a, b)| (n + a, p + b));
    println!(
        "adversarial: {numbers} numeric flags × {} values + {paths} path arguments × {} kinds = {} cases: {} run as processes in {:.0} s, {in_process} refused by clap's parser in process",
        VALUES.len(),
        KINDS.len(),
        cases.len() + in_process,
        cases.len(),
        started.elapsed().as_secs_f64()
    );
    for (name, (n, p)) in &counts {
        println!("  {name}: {n} numeric, {p} path");
    }
    let cut = cut.into_inner().unwrap();
    println!("  accepted and cut at the deadline: {}", cut.len());
    println!(
        "  value arguments neither numeric nor paths (not fed): {}",
        uncovered.join(", ")
    );
    let failures = failures.into_inner().unwrap();
    assert!(
        failures.is_empty(),
        "{} of {} cases broke the rule:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    assert_eq!(done.load(Ordering::Relaxed), cases.len());
    // The walk reached the commands and their flags (a tree it could not read fails here).
    assert!(numbers >= 60 && paths >= 10, "{counts:?}");
    assert_eq!(
        numbers * VALUES.len() + paths * KINDS.len(),
        cases.len() + in_process
    );
    let _ = std::fs::set_permissions(
        fx.dir.join("ro-dir"),
        std::os::unix::fs::PermissionsExt::from_mode(0o755),
    );
    let _ = std::fs::remove_dir_all(&fx.dir);
}
