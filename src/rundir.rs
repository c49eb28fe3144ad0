//! A run directory of `shellflip train`: its files, its lock and its rules
//! (`docs/reliability.md` lists what each bad case does).
//!
//! - Files: `config.json` (what defines the run), `checkpoint.bin` (the whole
//!   training state), `train.mcap` (the training curve and validation
//!   rollouts; `train.mcap.partial` while being written), `validation.json`
//!   (the learning curve on the validation seeds) and `eval.json` (the final
//!   Table 2 row). Each is written through [`crate::files`]: complete or
//!   not at all.
//! - One process at a time: the directory is locked (`flock`) for as long as
//!   a `train` works in it; a second one is refused.
//! - A new run goes into a new or empty directory only; a directory that holds
//!   files but no run is refused, so nothing of the user's is overwritten.
//! - A directory with `config.json` but no checkpoint yet (killed before the
//!   first checkpoint) resumes from step 0.
//! - What `config.json` holds and the rules of resuming are training's
//!   ([`crate::train`]).

use crate::error::{Error, ErrorKind, Result};
use sha2::{Digest, Sha256};
use std::fs::{File, TryLockError};
use std::path::{Path, PathBuf};

/// File name of the run's configuration.
pub const CONFIG: &str = "config.json";
/// File name of the checkpoint.
pub const CHECKPOINT: &str = "checkpoint.bin";
/// File name of the training log.
pub const TRAIN_LOG: &str = "train.mcap";
/// File name of the final evaluation.
pub const EVAL: &str = "eval.json";
/// File name of the learning curve on the validation seeds (and restarts).
pub const VALIDATION: &str = "validation.json";
/// Every file a run directory may hold (the log also as `.partial`).
pub const FILES: [&str; 6] = [
    CONFIG,
    CHECKPOINT,
    TRAIN_LOG,
    "train.mcap.partial",
    EVAL,
    VALIDATION,
];

/// Most torch or worker threads any command accepts.
pub const MAX_THREADS: usize = 256;
/// Most episodes of one evaluation (`eval --episodes`, `final_episodes`).
pub const MAX_EPISODES: usize = 10_000;

/// The checkpoint of the run in `dir`.
pub fn checkpoint_path(dir: &Path) -> PathBuf {
    dir.join(CHECKPOINT)
}

/// Every file of the run in `dir` that exists: the inputs of `eval --policy`
/// and `export`, which their outputs must not replace.
pub fn run_files(dir: &Path) -> Vec<PathBuf> {
    FILES
        .iter()
        .map(|f| dir.join(f))
        .filter(|p| p.exists())
        .collect()
}

/// `n` threads are within 1..=[`MAX_THREADS`]; `setting` names the field
/// that holds them (an [`ErrorKind::Invalid`] error).
pub fn check_threads(n: usize, setting: &'static str) -> Result<()> {
    if n == 0 || n > MAX_THREADS {
        return Err(Error::invalid(
            &[setting],
            format!("`{setting}` must be in 1..={MAX_THREADS}, got {n}"),
        ));
    }
    Ok(())
}

/// Lower-case hex SHA-256.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Where a run directory stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// `config.json` but no checkpoint: the run resumes from step 0.
    Configured,
    /// A checkpoint: the run resumes from it.
    Checkpointed,
}

/// A run directory, locked by this process for as long as the value lives.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// The open directory holding the `flock`; closing it releases the lock.
    _lock: File,
}

impl RunDir {
    /// Creates `path` (or takes it when empty) for a new run and locks it.
    pub fn create(path: &Path) -> Result<RunDir> {
        let shown = path.display();
        if path.exists() && !path.is_dir() {
            return Err(Error::new(format!(
                "run directory {shown} is not a directory"
            )));
        }
        std::fs::create_dir_all(path).map_err(|e| {
            Error::new(format!(
                "cannot create run directory {shown}: {}",
                crate::error::io_cause(&e)
            ))
        })?;
        let dir = RunDir::lock(path)?;
        if dir.config().exists() {
            return Err(Error::of_kind(
                ErrorKind::RunExists,
                format!("{shown} already holds a run"),
            ));
        }
        let mut others: Vec<String> = std::fs::read_dir(path)
            .map_err(|e| {
                Error::new(format!(
                    "cannot list {shown}: {}",
                    crate::error::io_cause(&e)
                ))
            })?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        if !others.is_empty() {
            others.sort();
            others.truncate(3);
            return Err(Error::of_kind(
                ErrorKind::NotEmpty,
                format!(
                    "{shown} is not empty and holds no run (it has {})",
                    others.join(", ")
                ),
            ));
        }
        Ok(dir)
    }

    /// Opens the run in `path` to resume it and locks it.
    pub fn open(path: &Path) -> Result<(RunDir, State)> {
        let shown = path.display();
        if !path.is_dir() {
            return Err(Error::of_kind(
                ErrorKind::NoRun,
                format!("run directory {shown} does not exist"),
            ));
        }
        let dir = RunDir::lock(path)?;
        if !dir.config().exists() {
            return Err(Error::of_kind(
                ErrorKind::NoRun,
                format!("{shown} holds no run (no {CONFIG})"),
            ));
        }
        let state = if dir.checkpoint().exists() {
            State::Checkpointed
        } else {
            State::Configured
        };
        Ok((dir, state))
    }

    /// Takes the directory's lock without waiting.
    fn lock(path: &Path) -> Result<RunDir> {
        let shown = path.display();
        let file = File::open(path).map_err(|e| {
            Error::new(format!(
                "cannot open run directory {shown}: {}",
                crate::error::io_cause(&e)
            ))
        })?;
        match file.try_lock() {
            Ok(()) => Ok(RunDir {
                path: path.to_path_buf(),
                _lock: file,
            }),
            Err(TryLockError::WouldBlock) => Err(Error::of_kind(
                ErrorKind::Locked,
                format!(
                    "run directory {shown} is in use by another shellflip train (it is locked)"
                ),
            )),
            Err(TryLockError::Error(e)) => Err(Error::new(format!(
                "cannot lock run directory {shown}: {}",
                crate::error::io_cause(&e)
            ))),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
    pub fn config(&self) -> PathBuf {
        self.path.join(CONFIG)
    }
    pub fn checkpoint(&self) -> PathBuf {
        checkpoint_path(&self.path)
    }
    pub fn train_log(&self) -> PathBuf {
        self.path.join(TRAIN_LOG)
    }
    pub fn eval(&self) -> PathBuf {
        self.path.join(EVAL)
    }

    /// Writes `name` in the directory atomically (complete or not at all).
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let path = self.path.join(name);
        let target = crate::files::output_target(&path, "run file", &[])?;
        crate::files::write_bytes(&target, bytes)
    }
}

/// `runs/<UTC time>` for the current time, e.g. `runs/20261214T055600Z`.
pub fn default_run_dir() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(utc_stamp(secs))
}

/// `YYYYMMDDTHHMMSSZ` for `secs` since the Unix epoch (proleptic Gregorian).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_refusal_has_its_kind() {
        let dir = std::env::temp_dir().join(format!("shellflip-rundir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let kind = |r: Result<RunDir>| r.unwrap_err().kind();
        assert_eq!(kind(RunDir::open(&dir).map(|(d, _)| d)), ErrorKind::NoRun);
        let run = RunDir::create(&dir).unwrap();
        assert_eq!(kind(RunDir::create(&dir)), ErrorKind::Locked);
        run.write(CONFIG, b"{}").unwrap();
        drop(run);
        assert_eq!(kind(RunDir::create(&dir)), ErrorKind::RunExists);
        std::fs::remove_file(dir.join(CONFIG)).unwrap();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        assert_eq!(kind(RunDir::create(&dir)), ErrorKind::NotEmpty);
        assert_eq!(kind(RunDir::open(&dir).map(|(d, _)| d)), ErrorKind::NoRun);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
