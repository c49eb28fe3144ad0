//! MCAP logs of rollouts and training runs, readable by Foxglove and by `compare`.
//!
//! The layout (topics, schemas, log times) is described in `docs/foxglove.md`
//! and named in one place, [`format`](mod@format): [`writer`] writes it, [`reader`] reads
//! it back into traces (neither uses the other), [`scene`] draws
//! the robot for Foxglove's 3D panel, [`schemas`] holds the JSON Schemas,
//! [`live`] streams the same channels to Foxglove as they are written.

pub mod format;
pub mod live;
mod messages;
pub mod reader;
pub mod scene;
pub mod schemas;
pub mod writer;

pub use live::Live;
pub use reader::{read_run, Run};
pub use writer::RunInfo;

use crate::error::Result;
use crate::metrics::Table2;
use crate::robot::Robot;
use crate::rollout::Trace;
use crate::sim::Model;
use std::path::Path;
use writer::LogWriter;

/// One finished training episode: the record `/train/episode` logs and the
/// run's checkpoint keeps (its history, re-logged on resume).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainEpisode {
    pub episode: usize,
    /// Environment steps taken so far in the run.
    pub env_steps: u64,
    /// Undiscounted return of the episode (`ret` in checkpoints of earlier versions).
    #[serde(rename = "return", alias = "ret")]
    pub ret: f64,
    /// Control steps in the episode.
    pub length: usize,
    pub recovered: bool,
    /// Mean losses over the updates made during the episode (`None` before
    /// learning starts, and for the actor when no update reached it).
    pub critic_loss: Option<f64>,
    pub actor_loss: Option<f64>,
    /// Environment steps per second, learning included, over the episode.
    pub steps_per_s: f64,
}

/// An `eval` log being written, one episode at a time (under a temporary name
/// until [`EvalLog::finish`]), so writing overlaps the simulation of later
/// episodes; to a file, to a live server, or both.
pub struct EvalLog {
    writer: LogWriter,
}

impl EvalLog {
    /// Starts `path` and/or the channels on `live` (at least one) for a batch
    /// on `model` whose shell edge is at `edge_angle` (rad).
    pub fn create(
        path: Option<&Path>,
        live: Option<&Live>,
        info: &RunInfo,
        model: &Model,
        edge_angle: f64,
    ) -> Result<EvalLog> {
        Ok(EvalLog {
            writer: LogWriter::create(info, model, edge_angle, path, live, false)?,
        })
    }

    /// Appends one episode (3D included when the trace holds poses).
    pub fn trace(&mut self, trace: &Trace) -> Result<()> {
        self.writer.trace(trace)
    }

    /// Writes the summary (the push tolerances of `row`), completes the file
    /// and moves it to its final name.
    pub fn finish(mut self, row: &Table2) -> Result<()> {
        self.writer.summary(row)?;
        self.writer.finish()
    }

    /// Gives the file up after an error: the partial file is removed.
    pub fn abandon(self) {
        self.writer.abandon()
    }
}

/// Checks `path` as the output `what` (as [`crate::files::output_target`]
/// names it in errors) under the rule of
/// [`crate::files::output_target`], its `.partial` name included; returns
/// the path to write.
pub fn check_output(path: &Path, what: &str, inputs: &[&Path]) -> Result<std::path::PathBuf> {
    let target = crate::files::output_target(path, what, inputs)?;
    crate::files::output_target(&writer::partial_path(&target), what, inputs)?;
    Ok(target)
}

/// Writes an `eval` batch (every trace, 3D included when the traces hold poses)
/// to `path` at once, atomically (temporary name, renamed when complete).
pub fn write_eval(
    path: &Path,
    info: &RunInfo,
    model: &Model,
    traces: &[Trace],
    row: &Table2,
) -> Result<()> {
    let edge_angle = match traces.first() {
        Some(t) => t.edge_angle,
        None => Robot::new(model)?.edge_angle,
    };
    let mut log = EvalLog::create(Some(path), None, info, model, edge_angle)?;
    for t in traces {
        log.trace(t)?;
    }
    log.finish(row)
}

/// Training episodes between two forced chunk ends, so a killed run loses at most these.
const TRAIN_FLUSH_EVERY: usize = 50;

/// A training log being written: `/train/episode` per episode plus evaluation
/// rollouts; to its file, and to a live server when given one.
pub struct TrainLog {
    writer: LogWriter,
    episodes: usize,
    /// Rollouts in the file (copied ones included).
    rollouts: usize,
}

impl TrainLog {
    /// Starts `path` (written under a temporary name until [`TrainLog::finish`])
    /// and the same channels on `live`.
    pub fn create(
        path: &Path,
        live: Option<&Live>,
        info: &RunInfo,
        model: &Model,
    ) -> Result<TrainLog> {
        let edge_angle = Robot::new(model)?.edge_angle;
        Ok(TrainLog {
            writer: LogWriter::create(info, model, edge_angle, Some(path), live, true)?,
            episodes: 0,
            rollouts: 0,
        })
    }
    /// Starts `path` for a resumed run: copies from `old` (the bytes of the
    /// run's earlier log, if any) the first `train_episodes` training
    /// episodes and the first `rollouts.0` rollouts, the next going at log
    /// time `rollouts.1` (all rollouts if `None`); returns the log and how
    /// many training episodes it copied. The same channels go to `live`.
    pub fn resume(
        path: &Path,
        live: Option<&Live>,
        info: &RunInfo,
        model: &Model,
        old: Option<&[u8]>,
        train_episodes: usize,
        rollouts: Option<(usize, u64)>,
    ) -> Result<(TrainLog, usize)> {
        let mut log = TrainLog::create(path, live, info, model)?;
        let copied = match old {
            Some(bytes) => {
                log.writer
                    .copy_from(bytes, &info.controller, train_episodes, rollouts)?
            }
            None => 0,
        };
        log.episodes = copied;
        log.rollouts = rollouts.map_or(0, |r| r.0);
        Ok((log, copied))
    }

    /// Log time (ns) at which the next rollout will start: kept in the
    /// checkpoint, so a resumed log knows which rollouts belong to it.
    pub fn next_slot_ns(&self) -> u64 {
        self.writer.next_slot_ns()
    }

    /// Rollouts written so far (a resumed log's copied ones included).
    pub fn rollouts(&self) -> usize {
        self.rollouts
    }

    /// Appends one training episode (log time: episode index × 20 s).
    pub fn episode(&mut self, e: &TrainEpisode) -> Result<()> {
        self.writer
            .train_episode(e.episode as f64 * format::SLOT_S, e)?;
        self.episodes += 1;
        if self.episodes.is_multiple_of(TRAIN_FLUSH_EVERY) {
            self.writer.flush()?;
        }
        Ok(())
    }
    /// Appends one evaluation rollout of the current policy (in the next 20 s slot).
    pub fn rollout(&mut self, trace: &Trace) -> Result<()> {
        self.writer.trace(trace)?;
        self.rollouts += 1;
        self.writer.flush()
    }
    /// Completes the file and moves it to its final name.
    pub fn finish(self) -> Result<()> {
        self.writer.finish()
    }
}
