//! Helpers of the tests that train real runs (`tests/ddpg.rs`,
//! `tests/warm_start.rs`): small networks, a short schedule, the options of a
//! run, scratch directories and a directory's bytes.

use shellflip::ddpg::Hyper;
use shellflip::train::{Options, Schedule};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Small networks: with [`short`], a run of a few seconds.
pub fn small() -> Hyper {
    Hyper {
        actor_hidden: vec![32, 32],
        critic_hidden: vec![64, 64],
        batch_size: 64,
        warmup_steps: 1_000,
        ..Hyper::default()
    }
}

/// A short schedule of `steps` env steps, validating every 2 000 on 2 episodes.
pub fn short(steps: u64) -> Schedule {
    Schedule {
        steps,
        eval_every: 2_000,
        eval_episodes: 2,
        ..Schedule::default()
    }
}

/// A run's options: `final_episodes` in its final evaluation, stopped by
/// `stop` or after `stop_after_steps`.
pub fn options(
    final_episodes: usize,
    stop: &AtomicBool,
    stop_after_steps: Option<u64>,
) -> Options<'_> {
    Options {
        stop,
        stop_after_steps,
        report: None,
        final_episodes,
        live: None,
    }
}

/// A fresh scratch directory for test `name` of the test file `file`.
pub fn scratch(file: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shellflip-{file}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every byte of every file in `dir`, by name.
pub fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}
