//! MCAP logs of rollouts and training runs, readable by Foxglove and by `compare`.
//!
//! (The API below is fixed; its implementation is being written.)

use crate::error::{Error, Result};
use crate::metrics::Table2;
use crate::rollout::Trace;
use crate::sim::Model;
use std::path::Path;

/// What a log records about the run that produced it (the `shellflip` metadata record).
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// Topic prefix and controller name: "pid", "lqr", "energy", "swing", "ddpg".
    pub controller: String,
    pub seed: u64,
    /// The MJCF file's text (attached to the log; its sha256 goes in the metadata).
    pub mjcf_text: String,
    /// Every parameter of the run (env config, controller gains, plan, hyperparameters).
    pub parameters: serde_json::Value,
}

/// One finished training episode, for `/train/episode`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainEpisode {
    pub episode: usize,
    /// Environment steps taken so far in the run.
    pub env_steps: u64,
    /// Undiscounted return of the episode.
    #[serde(rename = "return")]
    pub ret: f64,
    /// Control steps in the episode.
    pub length: usize,
    pub recovered: bool,
    /// Mean losses over the updates made during the episode (NaN before learning starts).
    pub critic_loss: f64,
    pub actor_loss: f64,
    /// Environment steps per second, learning included, over the episode.
    pub steps_per_s: f64,
}

/// Writes an `eval` batch (every trace, 3D included when the traces hold poses)
/// to `path`, atomically (temporary name, renamed when complete).
pub fn write_eval(_path: &Path, _info: &RunInfo, _model: &Model, _traces: &[Trace], _row: &Table2) -> Result<()> {
    Err(Error::new("MCAP logging is not built yet"))
}

/// A training log being written: `/train/episode` per episode plus evaluation rollouts.
pub struct TrainLog {}

impl TrainLog {
    /// Starts `path` (written under a temporary name until [`TrainLog::finish`]).
    pub fn create(_path: &Path, _info: &RunInfo, _model: &Model) -> Result<TrainLog> {
        Err(Error::new("MCAP logging is not built yet"))
    }
    /// Appends one training episode.
    pub fn episode(&mut self, _e: &TrainEpisode) -> Result<()> {
        Err(Error::new("MCAP logging is not built yet"))
    }
    /// Appends one evaluation rollout of the current policy.
    pub fn rollout(&mut self, _trace: &Trace) -> Result<()> {
        Err(Error::new("MCAP logging is not built yet"))
    }
    /// Completes the file and moves it to its final name.
    pub fn finish(self) -> Result<()> {
        Err(Error::new("MCAP logging is not built yet"))
    }
}
