//! Mutation tests of the readers: a real MCAP log, checkpoint, `config.json`
//! and randomization file (made by the binary) with seeded random byte flips
//! and with forged fields (sizes, lengths, shapes, numbers, types), each read
//! by the reader the commands use. Every mutant must give a value or an
//! error — never a panic, never a hang (each reader's mutants run on a
//! thread that must finish within a deadline) — and a value read from a
//! forged file must still pass its own validation or be refused by it.

use sha2::{Digest, Sha256};
use shellflip::rng::Rng;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const MJCF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml");
const BIN: &str = env!("CARGO_BIN_EXE_shellflip");

/// Time for all the mutants of one reader.
const DEADLINE: Duration = Duration::from_secs(120);

/// A fresh scratch directory.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shellflip-mut-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(args: &[&str]) {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `bytes` with 1 to 8 bytes flipped at random places (seeded).
fn flipped(bytes: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for _ in 0..1 + rng.below(8) {
        let i = rng.below(b.len());
        b[i] ^= 1 << rng.below(8);
    }
    b
}

/// Values a forged field gets.
const FORGED: [&str; 12] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "18446744073709551615",
    "1000000000000",
    "0.5",
    "null",
    "\"x\"",
    "[]",
    "[[3.5, 3.5]]",
    "{}",
];

/// Every JSON text made from `value` by replacing one leaf (a number, string,
/// bool or null, at any depth) with each of [`FORGED`].
fn forgeries(value: &serde_json::Value) -> Vec<String> {
    fn leaves(v: &serde_json::Value, at: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    at.push(k.clone());
                    leaves(x, at, out);
                    at.pop();
                }
            }
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    at.push(i.to_string());
                    leaves(x, at, out);
                    at.pop();
                }
                if a.is_empty() {
                    out.push(at.clone());
                }
            }
            _ => out.push(at.clone()),
        }
    }
    let mut paths = Vec::new();
    leaves(value, &mut Vec::new(), &mut paths);
    let mut texts = Vec::new();
    for path in &paths {
        for f in FORGED {
            let mut v = value.clone();
            let pointer: String = path.iter().map(|p| format!("/{p}")).collect();
            *v.pointer_mut(&pointer).unwrap() = serde_json::from_str(f).unwrap();
            texts.push(v.to_string());
        }
    }
    texts
}

/// Runs `check` on each mutant on a thread of its own (as a whole, within
/// [`DEADLINE`]); returns (mutants, read, refused). A panic fails the test
/// with the mutant's number.
fn each<T: Send + 'static>(
    what: &str,
    mutants: Vec<T>,
    check: impl Fn(&T) -> Result<(), String> + Send + 'static,
) -> (usize, usize, usize) {
    let n = mutants.len();
    let (tx, rx) = std::sync::mpsc::channel();
    let name = what.to_string();
    let what = what.to_string();
    std::thread::spawn(move || {
        let mut read = 0;
        for (i, m) in mutants.iter().enumerate() {
            match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(m))) {
                Ok(Ok(())) => read += 1,
                Ok(Err(_)) => {}
                Err(_) => {
                    let _ = tx.send(Err(format!("{what}: mutant {i} panicked")));
                    return;
                }
            }
        }
        let _ = tx.send(Ok(read));
    });
    match rx.recv_timeout(DEADLINE) {
        Ok(Ok(read)) => {
            println!(
                "mutation: {name}: {n} mutants, {read} read, {} refused",
                n - read
            );
            (n, read, n - read)
        }
        Ok(Err(e)) => panic!("{e}"),
        Err(_) => panic!("the mutants took longer than {DEADLINE:?}: a reader hangs"),
    }
}

/// A run directory of a tiny training, and a log of one `eval` episode.
fn fixtures(dir: &Path) -> (PathBuf, PathBuf) {
    let run = dir.join("run");
    let log = dir.join("pid.mcap");
    ok(&[
        "eval",
        MJCF,
        "--controller",
        "pid",
        "--episodes",
        "2",
        "--threads",
        "1",
        "--log",
        log.to_str().unwrap(),
    ]);
    ok(&[
        "train",
        MJCF,
        "--out",
        run.to_str().unwrap(),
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
    ]);
    (run, log)
}

#[test]
fn flipped_and_forged_logs_checkpoints_configs_and_ranges_never_panic_or_hang() {
    let dir = scratch("readers");
    let (run, log) = fixtures(&dir);
    let mut rng = Rng::new(26);

    // MCAP logs: flips anywhere, and forged record lengths (a u64 after
    // each opcode byte of the first records) — the reader bounds every size.
    let bytes = std::fs::read(&log).unwrap();
    let mut logs: Vec<Vec<u8>> = (0..400).map(|_| flipped(&bytes, &mut rng)).collect();
    for at in (8..bytes.len().min(4096)).step_by(37) {
        for len in [u64::MAX, 1 << 40, 0, 1] {
            let mut b = bytes.clone();
            if at + 9 <= b.len() {
                b[at + 1..at + 9].copy_from_slice(&len.to_le_bytes());
                logs.push(b);
            }
        }
    }
    let (n_log, _, _) = each("log", logs, |b| {
        shellflip::log::reader::read_bytes(b)
            .map(|run| {
                // What compare computes from it must not panic either.
                let _ = shellflip::metrics::table2(&run.controller, &run.traces, None);
            })
            .map_err(|e| e.to_string())
    });

    // Checkpoints: flips (the checksum refuses them) and forged headers
    // with the checksum made right again (shapes, counts, hyperparameters).
    let ck = std::fs::read(run.join("checkpoint.bin")).unwrap();
    let magic = b"shellflip-ddpg-checkpoint-v1\n".len();
    let head_len = u64::from_le_bytes(ck[magic..magic + 8].try_into().unwrap()) as usize;
    let head: serde_json::Value =
        serde_json::from_slice(&ck[magic + 8..magic + 8 + head_len]).unwrap();
    let rest = &ck[magic + 8 + head_len..ck.len() - 32];
    let forge = |text: &str| {
        let mut b = ck[..magic].to_vec();
        b.extend_from_slice(&(text.len() as u64).to_le_bytes());
        b.extend_from_slice(text.as_bytes());
        b.extend_from_slice(rest);
        let sum = Sha256::digest(&b);
        b.extend_from_slice(&sum);
        b
    };
    let mut cks: Vec<Vec<u8>> = (0..100).map(|_| flipped(&ck, &mut rng)).collect();
    let forged_heads = forgeries(&head);
    let step = (forged_heads.len() / 600).max(1);
    cks.extend(forged_heads.iter().step_by(step).map(|t| forge(t)));
    // Flipped tensor bytes under a good checksum: weights that are NaN or huge.
    for _ in 0..50 {
        let mut body = rest.to_vec();
        let i = rng.below(body.len());
        body[i] = 0xff;
        let mut b = ck[..magic + 8 + head_len].to_vec();
        b.extend_from_slice(&body);
        let sum = Sha256::digest(&b);
        b.extend_from_slice(&sum);
        cks.push(b);
    }
    let config = shellflip::train::read_config(&run).unwrap();
    let hyper = config.hyper.clone();
    let ck_dir = dir.join("ck");
    std::fs::create_dir_all(&ck_dir).unwrap();
    let path = ck_dir.join("checkpoint.bin");
    let (n_ck, _, _) = each("checkpoint", cks, move |b| {
        std::fs::write(&path, b).unwrap();
        let policy = shellflip::ddpg::Policy::load(&path).map_err(|e| e.to_string());
        let agent = shellflip::ddpg::Agent::load(&path, &hyper).map_err(|e| e.to_string());
        policy.and(agent).map(|_| ())
    });

    // config.json: flips of its text and every field forged, read and
    // validated as `--resume` does.
    let text = std::fs::read_to_string(run.join("config.json")).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut configs: Vec<Vec<u8>> = (0..300)
        .map(|_| flipped(text.as_bytes(), &mut rng))
        .collect();
    configs.extend(forgeries(&value).into_iter().map(String::into_bytes));
    let cfg_dir = dir.join("cfg");
    std::fs::create_dir_all(&cfg_dir).unwrap();
    let timestep = shellflip::sim::Model::from_xml_file(Path::new(MJCF))
        .unwrap()
        .timestep();
    let (n_cfg, _, _) = each("config.json", configs, move |b| {
        std::fs::write(cfg_dir.join("config.json"), b).unwrap();
        let c = shellflip::train::read_config(&cfg_dir).map_err(|e| e.to_string())?;
        c.validate(timestep).map_err(|e| e.to_string())
    });

    // Randomization ranges: flips and forged fields; what is read is valid.
    let ranges = serde_json::to_value(shellflip::env::Randomization::default()).unwrap();
    let text = ranges.to_string();
    let mut files: Vec<Vec<u8>> = (0..300)
        .map(|_| flipped(text.as_bytes(), &mut rng))
        .collect();
    files.extend(forgeries(&ranges).into_iter().map(String::into_bytes));
    files.push(b"[[3.5, 3.5]]".to_vec());
    let r_path = dir.join("ranges.json");
    let (n_r, _, _) = each("randomization", files, move |b| {
        std::fs::write(&r_path, b).unwrap();
        let r = shellflip::env::Randomization::from_file(&r_path).map_err(|e| e.to_string())?;
        r.validate()
    });

    println!(
        "mutation: {n_log} logs, {n_ck} checkpoints, {n_cfg} config.json, {n_r} randomization files"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_randomization_file_is_read_by_its_keys_only() {
    let dir = scratch("positional");
    let path = dir.join("r.json");
    std::fs::write(&path, "[[3.5, 3.5]]").unwrap();
    let e = shellflip::env::Randomization::from_file(&path).unwrap_err();
    assert!(
        e.to_string()
            .contains("must be a JSON object of named keys, not an array"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
