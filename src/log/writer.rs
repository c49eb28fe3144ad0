//! Writes shellflip's MCAP layout (`docs/foxglove.md`): metadata, the MJCF
//! attachment, and per rollout its state, events and 3D transforms; and sends
//! the same messages to a [`Live`] Foxglove WebSocket server when given one.
//!
//! The file is written under `<name>.partial` and renamed by [`LogWriter::finish`];
//! chunks are zstd-compressed, so a killed run leaves a `.partial` file readable
//! up to its last complete chunk. Nothing depends on the clock or the host, so
//! the same inputs give the same bytes.

use super::format::{
    attachment, meta, records, topic, Schema, MESSAGE_ENCODING, SCHEMA_ENCODING, SLOT_NS,
};
use super::live::{Live, LiveChannel};
use super::messages::{EventKind, EventMsg, StateMsg, TfView, Time, Unwrap};
use super::{scene, schemas};
use crate::env::terrain::{self, Ground};
use crate::error::{Context, Error, Result};
use crate::metrics::Table2;
use crate::rollout::Trace;
use crate::sim::Model;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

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

/// zstd's fastest level: logging must cost little next to the simulation
/// (level 3 takes about twice as long for files about 10 % smaller).
const ZSTD_LEVEL: u32 = 1;

/// Nanoseconds of log time for `t` seconds.
fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// Channels (indices into [`LogWriter::outputs`]) of one controller's topics.
struct Channels {
    state: usize,
    event: usize,
    tf: usize,
    scene: usize,
}

/// Where one channel's messages go: its MCAP channel and its live channel.
struct Output {
    mcap: Option<u16>,
    live: Option<LiveChannel>,
}

/// The MCAP file being written, under its temporary name.
struct FileOut {
    mcap: Writer<BufWriter<File>>,
    partial: PathBuf,
    path: PathBuf,
}

/// A log being written: to an MCAP file, to a live server, or both.
pub struct LogWriter {
    file: Option<FileOut>,
    outputs: Vec<Output>,
    channels: Channels,
    train: Option<usize>,
    /// The scene message, sent again to live clients at each rollout (a client
    /// that connects late gets the robot too).
    scene: Vec<u8>,
    /// Frame names of bodies 1.. for `/{c}/tf`.
    frames: Vec<String>,
    nbody: usize,
    /// Reused message buffer.
    buf: Vec<u8>,
    sequence: u32,
    /// Log time at which the next rollout starts.
    next_slot_ns: u64,
    /// A generated terrain's model and body, to draw each episode's ground.
    terrain: Option<TerrainScene>,
}

/// What drawing an episode's ground takes: the shared terrain model (each
/// episode's ground is written into a copy) and the frames' prefix.
struct TerrainScene {
    model: Model,
    controller: String,
}

/// What an earlier log in `bytes` offers a resumed training run: `None` when
/// it is not a training log (no `/train/episode` channel: an `eval` log left
/// in the run directory, garbage), else the complete rollouts of
/// `controller` it holds (the episodes whose terminal event it has), in the
/// order [`LogWriter::copy_from`] copies them.
pub fn training_rollouts(bytes: &[u8], controller: &str) -> Option<usize> {
    let event = topic::event(controller);
    let (mut training, mut events, mut ended) = (false, None, 0);
    for record in records(bytes) {
        let Ok(record) = record else { break };
        match record {
            mcap::records::Record::Channel(c) if c.topic == topic::TRAIN => training = true,
            mcap::records::Record::Channel(c) if c.topic == event => events = Some(c.id),
            mcap::records::Record::Message { header, data }
                if Some(header.channel_id) == events
                    && serde_json::from_slice::<EventMsg>(&data).is_ok_and(|m| m.terminal()) =>
            {
                ended += 1
            }
            _ => {}
        }
    }
    training.then_some(ended)
}

/// `path` with `.partial` appended.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_os_string();
    name.push(".partial");
    PathBuf::from(name)
}

impl LogWriter {
    /// Starts the log of the run `info` on `model` (shell edge at
    /// `edge_angle`) in `path` (as `path.partial`): header, metadata,
    /// attachment, the channels of `info.controller` (and `/train/episode`
    /// with `train`), and the scene; the same channels are advertised on
    /// `live`. Needs at least one of the two.
    pub fn create(
        info: &RunInfo,
        model: &Model,
        edge_angle: f64,
        path: Option<&Path>,
        live: Option<&Live>,
        train: bool,
    ) -> Result<LogWriter> {
        if path.is_none() && live.is_none() {
            return Err(Error::new("a log needs a file or a live server"));
        }
        let partial = path.map(partial_path);
        let named = |e: Error| match &partial {
            Some(p) => e.context(format!("cannot write {}", p.display())),
            None => e,
        };
        let file = match (path, &partial) {
            (Some(path), Some(partial)) => {
                Some(open_file(path, partial, info, edge_angle).map_err(named)?)
            }
            _ => None,
        };
        let mut w = LogWriter::start(file, live, info, model, train).map_err(named)?;
        w.start_scene(model, &info.controller).map_err(named)?;
        Ok(w)
    }

    /// The writer with its channels on `file` and `live`.
    fn start(
        mut file: Option<FileOut>,
        live: Option<&Live>,
        info: &RunInfo,
        model: &Model,
        train: bool,
    ) -> Result<LogWriter> {
        let c = &info.controller;
        let mut outputs = Vec::new();
        let mut channel = |name: String, schema: Schema| -> Result<usize> {
            let text = schemas::text(schema);
            let mcap = match file.as_mut() {
                Some(f) => {
                    let id = f
                        .mcap
                        .add_schema(schema.name(), SCHEMA_ENCODING, text.as_bytes())?;
                    Some(
                        f.mcap
                            .add_channel(id, &name, MESSAGE_ENCODING, &BTreeMap::new())?,
                    )
                }
                None => None,
            };
            let live = match live {
                Some(l) => Some(l.channel(&name, schema.name(), &text)?),
                None => None,
            };
            outputs.push(Output { mcap, live });
            Ok(outputs.len() - 1)
        };
        let channels = Channels {
            state: channel(topic::state(c), Schema::State)?,
            event: channel(topic::event(c), Schema::Event)?,
            tf: channel(topic::tf(c), Schema::FrameTransforms)?,
            scene: channel(topic::scene(c), Schema::SceneUpdate)?,
        };
        let train = if train {
            Some(channel(topic::TRAIN.into(), Schema::TrainEpisode)?)
        } else {
            None
        };
        Ok(LogWriter {
            file,
            outputs,
            channels,
            train,
            scene: Vec::new(),
            frames: (1..model.nbody())
                .map(|b| scene::frame(model, c, b))
                .collect(),
            nbody: model.nbody(),
            buf: Vec::with_capacity(4096),
            sequence: 0,
            next_slot_ns: 0,
            terrain: if terrain::is_generated(model) {
                Some(TerrainScene {
                    model: model.try_clone()?,
                    controller: c.clone(),
                })
            } else {
                None
            },
        })
    }

    /// Writes the scene at log time 0 and keeps it for late live clients.
    fn start_scene(&mut self, model: &Model, controller: &str) -> Result<()> {
        self.buf = serde_json::to_vec(&scene::scene_update(model, controller))?;
        self.emit(self.channels.scene, 0)?;
        self.scene = self.buf.clone();
        Ok(())
    }

    /// The whole scene again at log time `at`, on episode ground `g`
    /// (nothing on a model without a generated terrain). Whole, not the
    /// terrain alone: a Foxglove panel that seeks keeps only the last scene
    /// message, which must hold the robot too.
    fn ground_scene(&mut self, g: &Ground, at: u64) -> Result<()> {
        let Some(t) = &self.terrain else {
            return Ok(());
        };
        let mut m = t.model.try_clone()?;
        g.write(&mut m);
        self.buf = serde_json::to_vec(&scene::scene_update(&m, &t.controller))?;
        self.scene = self.buf.clone();
        if let Some(live) = &self.outputs[self.channels.scene].live {
            live.send(&self.scene, at);
        }
        self.emit(self.channels.scene, at)
    }

    /// Some output takes `channel`'s messages now (else they need not be serialized).
    fn wanted(&self, channel: usize) -> bool {
        let out = &self.outputs[channel];
        (self.file.is_some() && out.mcap.is_some())
            || out.live.as_ref().is_some_and(LiveChannel::wanted)
    }

    /// Serializes `msg` into the reused buffer and writes it at `log_ns`.
    fn message(&mut self, channel: usize, log_ns: u64, msg: &impl Serialize) -> Result<()> {
        if !self.wanted(channel) {
            return Ok(());
        }
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg)?;
        self.emit(channel, log_ns)
    }

    /// Writes the buffer as a message at `log_ns` (publish time = log time)
    /// to the file and sends it live.
    fn emit(&mut self, channel: usize, log_ns: u64) -> Result<()> {
        let out = &self.outputs[channel];
        if let (Some(f), Some(id)) = (self.file.as_mut(), out.mcap) {
            let header = MessageHeader {
                channel_id: id,
                sequence: self.sequence,
                log_time: log_ns,
                publish_time: log_ns,
            };
            f.mcap.write_to_known_channel(&header, &self.buf)?;
        }
        self.sequence = self.sequence.wrapping_add(1);
        if let Some(live) = &out.live {
            live.send(&self.buf, log_ns);
        }
        Ok(())
    }

    /// Log time (ns) at which the next rollout starts.
    pub fn next_slot_ns(&self) -> u64 {
        self.next_slot_ns
    }

    /// Names the file in an error of a write.
    fn named<T>(&self, r: Result<T>) -> Result<T> {
        match &self.file {
            Some(f) => r.map_err(|e| e.context(format!("cannot write {}", f.partial.display()))),
            None => r,
        }
    }

    /// Copies into this (new) log the messages of an earlier log of the
    /// same run held in `bytes`: `/train/episode` of the first
    /// `train_episodes` episodes and the first `rollouts.0` rollouts (all of
    /// them if `None`), in their file order and byte for byte; the next
    /// rollout then goes at log time `rollouts.1`. Returns the number of
    /// training episodes copied. A log cut short gives what it holds.
    pub fn copy_from(
        &mut self,
        bytes: &[u8],
        controller: &str,
        train_episodes: usize,
        rollouts: Option<(usize, u64)>,
    ) -> Result<usize> {
        let map: BTreeMap<String, usize> = [
            (topic::state(controller), self.channels.state),
            (topic::event(controller), self.channels.event),
            (topic::tf(controller), self.channels.tf),
        ]
        .into_iter()
        .collect();
        let mut channels: BTreeMap<u16, (usize, bool)> = BTreeMap::new();
        let (mut copied, mut ended) = (0, 0);
        let mut slot_end = 0;
        let wanted = rollouts.map_or(usize::MAX, |r| r.0);
        for record in records(bytes) {
            let Ok(record) = record else { break };
            match record {
                mcap::records::Record::Channel(c) => {
                    if c.topic == topic::TRAIN {
                        if let Some(t) = self.train {
                            channels.insert(c.id, (t, true));
                        }
                    } else if let Some(&to) = map.get(&c.topic) {
                        channels.insert(c.id, (to, false));
                    }
                }
                mcap::records::Record::Message { header, data } => {
                    let Some(&(to, is_train)) = channels.get(&header.channel_id) else {
                        continue;
                    };
                    if is_train {
                        if header.log_time >= train_episodes as u64 * SLOT_NS {
                            continue;
                        }
                        copied += 1;
                    } else {
                        if ended >= wanted {
                            continue;
                        }
                        if to == self.channels.event
                            && serde_json::from_slice::<EventMsg>(&data).is_ok_and(|m| m.terminal())
                        {
                            ended += 1;
                        }
                        slot_end = slot_end.max(header.log_time.max(1).div_ceil(SLOT_NS) * SLOT_NS);
                    }
                    self.buf.clear();
                    self.buf.extend_from_slice(&data);
                    let r = self.emit(to, header.log_time);
                    self.named(r)?;
                }
                _ => {}
            }
        }
        self.next_slot_ns = rollouts.map_or(slot_end, |r| r.1).max(self.next_slot_ns);
        Ok(copied)
    }

    /// Appends one rollout in the next free slot of log time.
    pub fn trace(&mut self, trace: &Trace) -> Result<()> {
        let r = self.write_trace(trace);
        self.named(r)
    }

    fn write_trace(&mut self, trace: &Trace) -> Result<()> {
        let per_sample = self.nbody * 7;
        let poses = !trace.poses.is_empty();
        if poses && trace.poses.len() != trace.samples.len() * per_sample {
            return Err(Error::new(format!(
                "episode {}: {} pose values for {} samples of {} bodies",
                trace.episode,
                trace.poses.len(),
                trace.samples.len(),
                self.nbody
            )));
        }
        // The reader ends an episode at its terminal event: one before the
        // last state would make a file that does not read back.
        let last = trace.samples.last().map_or(f64::NEG_INFINITY, |s| s.t);
        if let Some(e) = trace.events.iter().find(|e| is_terminal(e) && e.t() < last) {
            return Err(Error::new(format!(
                "episode {}: its end at t = {} s precedes its last state at t = {last} s",
                trace.episode,
                e.t()
            )));
        }
        let base = self.next_slot_ns;
        if let Some(live) = &self.outputs[self.channels.scene].live {
            live.send(&self.scene, base);
        }
        let ep = trace.episode;
        let start_t = trace.samples.first().map_or(0.0, |s| s.t);
        let start = EventMsg {
            t: start_t,
            episode: ep,
            kind: EventKind::EpisodeStart {
                seed: trace.seed,
                push: trace.push,
                ground: trace.ground.clone(),
            },
        };
        self.message(self.channels.event, base + ns(start_t), &start)?;
        if let Some(g) = &trace.ground {
            self.ground_scene(g, base + ns(start_t))?;
        }
        let mut events = trace.events.iter().peekable();
        let mut end_t = start_t;
        let mut unwrap = Unwrap::default();
        for (i, s) in trace.samples.iter().enumerate() {
            while let Some(e) = events.next_if(|e| e.t() <= s.t) {
                self.message(self.channels.event, base + ns(e.t()), &EventMsg::new(e, ep))?;
            }
            let at = base + ns(s.t);
            self.message(self.channels.state, at, &StateMsg::new(s, ep, &mut unwrap))?;
            if poses && self.wanted(self.channels.tf) {
                let tf = TfView {
                    timestamp: Time::from_ns(at),
                    parent: scene::WORLD,
                    frames: &self.frames,
                    poses: &trace.poses[i * per_sample..(i + 1) * per_sample],
                };
                // Not `message`: the view borrows the frame names while the buffer is written.
                self.buf.clear();
                serde_json::to_writer(&mut self.buf, &tf)?;
                self.emit(self.channels.tf, at)?;
            }
            end_t = s.t;
        }
        for e in events {
            self.message(self.channels.event, base + ns(e.t()), &EventMsg::new(e, ep))?;
            end_t = end_t.max(e.t());
        }
        let used = ns(end_t).max(1);
        self.next_slot_ns = base + used.div_ceil(SLOT_NS) * SLOT_NS;
        Ok(())
    }

    /// Appends one `/train/episode` message at `log_s` seconds of log time.
    pub fn train_episode(&mut self, log_s: f64, e: &impl Serialize) -> Result<()> {
        let channel = self
            .train
            .ok_or_else(|| Error::new("this log has no /train/episode channel"))?;
        let r = self.message(channel, ns(log_s), e);
        self.named(r)
    }

    /// Ends the current chunk and flushes it to the file, so a kill after this
    /// loses nothing written so far.
    pub fn flush(&mut self) -> Result<()> {
        let Some(f) = self.file.as_mut() else {
            return Ok(());
        };
        let r = f.mcap.flush().map_err(Error::from);
        self.named(r)
    }

    /// Writes the `shellflip.summary` metadata record (to the file only): the
    /// figures of `row` that cannot be recomputed from the episodes, the
    /// paper's push tolerance and the worst case (when it was searched).
    pub fn summary(&mut self, row: &Table2) -> Result<()> {
        let Some(f) = self.file.as_mut() else {
            return Ok(());
        };
        let value = row
            .push_tolerance_n
            .map_or_else(|| "null".to_string(), |f| format!("{f}"));
        let mut metadata = BTreeMap::from([(meta::summary::PUSH_TOLERANCE_N.to_string(), value)]);
        if let Some(w) = &row.worst_tolerance {
            metadata.insert(
                meta::summary::WORST_TOLERANCE.to_string(),
                serde_json::to_string(w)?,
            );
        }
        let r = f.mcap.write_metadata(&Metadata {
            name: meta::summary::NAME.into(),
            metadata,
        });
        self.named(r.map_err(Error::from))
    }

    /// Writes the summary section, closes the file and renames it to its final
    /// name; the live channels are closed.
    pub fn finish(self) -> Result<()> {
        let Some(mut f) = self.file else {
            return Ok(());
        };
        let partial = f.partial.clone();
        f.mcap
            .finish()
            .map_err(|e| Error::from(e).context(format!("cannot write {}", partial.display())))?;
        let file = f.mcap.into_inner().into_inner().map_err(|e| {
            Error::new(format!(
                "cannot write {}: {}",
                partial.display(),
                crate::error::io_cause(e.error())
            ))
        })?;
        file.sync_all().map_err(|e| {
            Error::new(format!(
                "cannot write {}: {}",
                partial.display(),
                crate::error::io_cause(&e)
            ))
        })?;
        std::fs::rename(&f.partial, &f.path).context(format!(
            "cannot rename {} to {}",
            f.partial.display(),
            f.path.display()
        ))
    }

    /// Gives up the file: closes and removes the partial file (after an
    /// error, so no broken file is left behind).
    pub fn abandon(self) {
        let partial = self.file.as_ref().map(|f| f.partial.clone());
        drop(self);
        if let Some(partial) = partial {
            let _ = std::fs::remove_file(partial);
        }
    }
}

/// An event that ends its episode (the reader closes the episode there).
fn is_terminal(e: &crate::rollout::Event) -> bool {
    use crate::rollout::Event;
    matches!(
        e,
        Event::Recovered { .. } | Event::Truncated { .. } | Event::Unstable { .. }
    )
}

/// Creates `partial` (the temporary name of `path`) with the header, the
/// metadata and the attachment.
fn open_file(path: &Path, partial: &Path, info: &RunInfo, edge_angle: f64) -> Result<FileOut> {
    let file =
        crate::files::create_fresh(partial).map_err(|e| Error::new(crate::error::io_cause(&e)))?;
    let options = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(ZSTD_LEVEL)
        .compression_threads(0)
        .profile("");
    let mut mcap = options.create(BufWriter::new(file))?;
    mcap.write_metadata(&Metadata {
        name: meta::run::NAME.into(),
        metadata: metadata(info, edge_angle)?,
    })?;
    mcap.attach(&Attachment {
        log_time: 0,
        create_time: 0,
        name: attachment::NAME.into(),
        media_type: attachment::MEDIA_TYPE.into(),
        data: Cow::Borrowed(info.mjcf_text.as_bytes()),
    })?;
    Ok(FileOut {
        mcap,
        partial: partial.to_path_buf(),
        path: path.to_path_buf(),
    })
}

/// The `shellflip` metadata record of a run.
fn metadata(info: &RunInfo, edge_angle: f64) -> Result<BTreeMap<String, String>> {
    let sha = Sha256::digest(info.mjcf_text.as_bytes());
    let hex: String = sha.iter().map(|b| format!("{b:02x}")).collect();
    Ok(BTreeMap::from([
        (meta::run::CONTROLLER.to_string(), info.controller.clone()),
        (meta::run::SEED.to_string(), info.seed.to_string()),
        (meta::run::MODEL_SHA256.to_string(), hex),
        (
            meta::run::PROGRAM_VERSION.to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        (
            meta::run::MUJOCO_VERSION.to_string(),
            crate::sim::mujoco_version(),
        ),
        (meta::run::EDGE_ANGLE.to_string(), format!("{edge_angle}")),
        (
            meta::run::PARAMETERS.to_string(),
            serde_json::to_string(&info.parameters)?,
        ),
    ]))
}
