//! Reads a shellflip MCAP file back into traces, with no simulator.
//!
//! One pass over the records in file order (no index needed), so a file cut
//! short — a `.partial` left by a killed run, or any prefix of a file — still
//! gives every episode that ended before the cut: reading stops at the first
//! broken record.

pub use super::format::records;
use super::format::{meta, topic};
use super::messages::{EventKind, EventMsg, StateMsg};
use crate::error::{Error, Result};
use crate::metrics::WorstTolerance;
use crate::rollout::Trace;
use mcap::records::Record;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// A run read back from its log.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// The `shellflip` metadata record.
    pub metadata: BTreeMap<String, String>,
    pub controller: String,
    /// Every complete episode, in file order (poses are not read back).
    pub traces: Vec<Trace>,
    /// `push_tolerance_n` of the `shellflip.summary` record: `None` when the
    /// record is missing (not an eval file, or cut short), `Some(None)` when
    /// no search was run.
    pub push_tolerance_n: Option<Option<f64>>,
    /// The worst-case tolerance of the `shellflip.summary` record (`eval
    /// --tolerance worst`); `None` when it was not searched, or in a log
    /// written before the summary carried it.
    pub worst_tolerance: Option<WorstTolerance>,
    /// The file ended properly (end magic read); false for a file cut short.
    pub complete: bool,
}

impl Run {
    /// The task the run's episodes were drawn from, from its `parameters`:
    /// their `task`, else `randomized` when the environment had
    /// randomization ranges, else `nominal` (logs older than the randomized task).
    pub fn task(&self) -> String {
        let params: serde_json::Value = self
            .metadata
            .get(meta::run::PARAMETERS)
            .and_then(|p| serde_json::from_str(p).ok())
            .unwrap_or_default();
        if let Some(t) = params["task"].as_str() {
            return t.to_string();
        }
        if params["env"]["randomization"].is_object() {
            "randomized".into()
        } else {
            "nominal".into()
        }
    }
}

/// What the reader knows while going through the records.
struct State {
    metadata: Option<BTreeMap<String, String>>,
    summary: Option<Option<f64>>,
    worst: Option<WorstTolerance>,
    edge_angle: f64,
    /// Channel id → true for state, false for event, of the run's controller.
    channels: HashMap<u16, bool>,
    /// Topics of the run's controller, once the metadata is read.
    topics: Option<(String, String)>,
    /// Channels seen before the metadata (kept so their messages can be classified).
    pending: Vec<(u16, String)>,
    current: Option<Trace>,
    traces: Vec<Trace>,
    /// Channel id of `/train/episode`, and its messages seen.
    train_channel: Option<u16>,
    train_episodes: usize,
}

impl State {
    fn classify(&mut self, id: u16, topic: &str) {
        if topic == topic::TRAIN {
            self.train_channel = Some(id);
        }
        if let Some((state, event)) = &self.topics {
            if topic == state {
                self.channels.insert(id, true);
            } else if topic == event {
                self.channels.insert(id, false);
            }
        } else {
            self.pending.push((id, topic.to_string()));
        }
    }

    fn on_metadata(&mut self, name: &str, map: BTreeMap<String, String>) -> Result<()> {
        if name == meta::summary::NAME {
            let v = map
                .get(meta::summary::PUSH_TOLERANCE_N)
                .map(String::as_str)
                .unwrap_or("null");
            self.summary = Some(if v == "null" {
                None
            } else {
                Some(
                    v.parse()
                        .map_err(|_| Error::new(format!("bad push_tolerance_n '{v}'")))?,
                )
            });
            self.worst = map
                .get(meta::summary::WORST_TOLERANCE)
                .map(|v| {
                    serde_json::from_str(v).map_err(|e| {
                        Error::new(format!(
                            "bad {} in {}: {e}",
                            meta::summary::WORST_TOLERANCE,
                            meta::summary::NAME
                        ))
                    })
                })
                .transpose()?;
            return Ok(());
        }
        if name != meta::run::NAME || self.metadata.is_some() {
            return Ok(());
        }
        let c = map
            .get(meta::run::CONTROLLER)
            .ok_or_else(|| Error::new("the shellflip metadata has no controller"))?
            .clone();
        let edge = map
            .get(meta::run::EDGE_ANGLE)
            .ok_or_else(|| Error::new("the shellflip metadata has no edge_angle"))?;
        self.edge_angle = edge.parse().map_err(|_| {
            Error::new(format!("bad edge_angle '{edge}' in the shellflip metadata"))
        })?;
        self.topics = Some((topic::state(&c), topic::event(&c)));
        self.metadata = Some(map);
        for (id, topic) in std::mem::take(&mut self.pending) {
            self.classify(id, &topic);
        }
        Ok(())
    }

    fn on_message(&mut self, channel: u16, data: &[u8]) -> Result<()> {
        if self.train_channel == Some(channel) {
            self.train_episodes += 1;
        }
        let Some(&is_state) = self.channels.get(&channel) else {
            return Ok(());
        };
        if is_state {
            let m: StateMsg = serde_json::from_slice(data)
                .map_err(|e| Error::new(format!("bad state message: {e}")))?;
            let sample = m.sample();
            match &mut self.current {
                // A forged or damaged time (negative, not a number, going
                // back) would give negative or NaN adjustment times.
                Some(tr)
                    if tr.episode == m.episode
                        && !(sample.t.is_finite()
                            && sample.t >= 0.0
                            && tr.samples.last().is_none_or(|p| sample.t >= p.t)) =>
                {
                    return Err(Error::new(format!(
                        "state of episode {} at t = {} s: times must be finite, from 0 on, in order",
                        m.episode, sample.t
                    )))
                }
                Some(tr) if tr.episode == m.episode => tr.samples.push(sample),
                _ => {
                    return Err(Error::new(format!(
                        "state of episode {} outside its episode",
                        m.episode
                    )))
                }
            }
            return Ok(());
        }
        let m: EventMsg = serde_json::from_slice(data)
            .map_err(|e| Error::new(format!("bad event message: {e}")))?;
        if let EventKind::EpisodeStart { seed, push, ground } = m.kind {
            if self.current.is_some() {
                return Err(Error::new(format!(
                    "episode {} starts before the last one ended",
                    m.episode
                )));
            }
            self.current = Some(Trace {
                episode: m.episode,
                seed,
                edge_angle: self.edge_angle,
                push,
                samples: Vec::new(),
                events: Vec::new(),
                poses: Vec::new(),
                ground,
            });
            return Ok(());
        }
        let terminal = m.terminal();
        match (&mut self.current, m.event()) {
            (Some(_), Some(e)) if !(e.t().is_finite() && e.t() >= 0.0) => {
                return Err(Error::new(format!(
                    "event of episode {} at t = {} s: times must be finite, from 0 on",
                    m.episode,
                    e.t()
                )))
            }
            // The adjustment time is the hold window's start: within the episode.
            (Some(_), Some(crate::rollout::Event::Recovered { t, since }))
                if !(since.is_finite() && (0.0..=t).contains(&since)) =>
            {
                return Err(Error::new(format!(
                    "episode {} recovered at t = {t} s since {since} s: the hold must start within the episode",
                    m.episode
                )))
            }
            (Some(tr), Some(e)) if tr.episode == m.episode => tr.events.push(e),
            _ => {
                return Err(Error::new(format!(
                    "event of episode {} outside its episode",
                    m.episode
                )))
            }
        }
        if terminal {
            self.traces.extend(self.current.take());
        }
        Ok(())
    }
}

/// `text` with every control character escaped (`\u{1b}`), safe to print.
fn printable(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// Reads `path`; refuses (one-line error) a file that is not MCAP, is not
/// a regular file, is larger than [`crate::files::MAX_LOG_BYTES`], has no
/// `shellflip` metadata, or holds no complete episode.
pub fn read_run(path: &Path) -> Result<Run> {
    let bytes = read_log_bytes(path)?;
    read_bytes(&bytes).map_err(|e| e.context(path.display()))
}

/// The bytes of the log at `path`, bounded (see [`read_run`]).
pub fn read_log_bytes(path: &Path) -> Result<Vec<u8>> {
    crate::files::read_limited(path, "log", crate::files::MAX_LOG_BYTES, Some(mcap::MAGIC))
}

/// [`read_run`] on the bytes of a file.
pub fn read_bytes(bytes: &[u8]) -> Result<Run> {
    if bytes.len() < mcap::MAGIC.len() || !bytes.starts_with(mcap::MAGIC) {
        return Err(Error::new("not an MCAP file"));
    }
    let records = records(bytes);
    let mut st = State {
        metadata: None,
        summary: None,
        worst: None,
        edge_angle: f64::NAN,
        channels: HashMap::new(),
        topics: None,
        pending: Vec::new(),
        current: None,
        traces: Vec::new(),
        train_channel: None,
        train_episodes: 0,
    };
    let mut complete = false;
    for record in records {
        let Ok(record) = record else {
            break; // cut short: keep what was read
        };
        match record {
            Record::Metadata(m) => st.on_metadata(&m.name, m.metadata)?,
            Record::Channel(c) => st.classify(c.id, &c.topic),
            Record::Message { header, data } => st.on_message(header.channel_id, &data)?,
            Record::Footer(_) => complete = true,
            _ => {}
        }
    }
    let complete = complete && bytes.ends_with(mcap::MAGIC);
    let metadata = st.metadata.ok_or_else(|| {
        Error::new(if complete {
            "no shellflip metadata: not a shellflip log"
        } else {
            "no shellflip metadata: not a shellflip log, or cut short before its metadata"
        })
    })?;
    if st.traces.is_empty() && st.train_episodes > 0 {
        return Err(Error::new(format!(
            "a training log of {} training episodes and no validation rollout yet: nothing for Table 2 yet",
            st.train_episodes
        )));
    }
    if st.traces.is_empty() {
        return Err(Error::new(if complete {
            "the log holds no episode"
        } else {
            "the log is cut short before its first complete episode"
        }));
    }
    Ok(Run {
        // Printed by `compare`: a control character (a terminal escape) is
        // shown escaped, never sent to the terminal.
        controller: metadata
            .get(meta::run::CONTROLLER)
            .map(|c| printable(c))
            .unwrap_or_default(),
        metadata,
        traces: st.traces,
        push_tolerance_n: st.summary,
        worst_tolerance: st.worst,
        complete,
    })
}
