//! One episode to draw: the model, and every body's world pose at each
//! control step — read back from a log's `/{controller}/tf` messages, or
//! recorded by running a controller.

use crate::control::Controller;
use crate::env::{Env, EnvConfig};
use crate::error::{Error, Result};
use crate::log::format::{attachment, records, topic};
use crate::robot::Robot;
use crate::rollout::{Event, Trace};
use crate::sim::Model;
use mcap::records::Record;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::Path;

/// How an episode ended, for the panel's caption.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ending {
    /// Recovered: ended at `t` (s), the hold window having begun at
    /// `since` (the adjustment time).
    Recovered { t: f64, since: f64 },
    /// Ran out of time at `t` (s).
    Truncated(f64),
    /// Stopped on unstable physics at `t` (s).
    Unstable(f64),
}

impl Ending {
    /// The end of `trace`, if its last event ended it.
    fn of(trace: &Trace) -> Option<Ending> {
        trace.events.iter().rev().find_map(|e| match *e {
            Event::Recovered { t, since } => Some(Ending::Recovered { t, since }),
            Event::Truncated { t } => Some(Ending::Truncated(t)),
            Event::Unstable { t, .. } => Some(Ending::Unstable(t)),
            _ => None,
        })
    }
}

/// An episode to draw.
pub struct Clip {
    /// The panel's name: the controller's.
    pub name: String,
    /// The model drawn (the episode's own: on the terrain task, with its ground).
    pub model: Model,
    /// The body the camera follows: the robot's shell.
    pub root: usize,
    /// Sim time of each sample (s), increasing.
    pub times: Vec<f64>,
    /// Per sample, every body's world pose: `nbody × 7` values (position
    /// xyz, quaternion wxyz), body 0 the world, as [`Trace::poses`].
    pub poses: Vec<f64>,
    /// How the episode ended.
    pub ending: Option<Ending>,
}

impl Clip {
    /// The clip of `trace` (which holds its poses) on `model`.
    fn of_trace(name: String, model: Model, trace: &Trace) -> Result<Clip> {
        let root = Robot::new(&model)?.shell;
        let per = 7 * model.nbody();
        if trace.samples.is_empty() || trace.poses.len() != per * trace.samples.len() {
            return Err(Error::new(format!(
                "episode {}: {} pose values for {} samples of {} bodies",
                trace.episode,
                trace.poses.len(),
                trace.samples.len(),
                model.nbody()
            )));
        }
        Ok(Clip {
            name,
            root,
            times: trace.samples.iter().map(|s| s.t).collect(),
            poses: trace.poses.clone(),
            ending: Ending::of(trace),
            model,
        })
    }

    /// Runs `ctrl` (named `name`) through one episode on `model` with the
    /// environment `cfg`, from `seed` (the episode's own seed, as
    /// [`crate::eval::episode_seed`] gives it), recording every pose: the
    /// same seed gives the same clip.
    pub fn run(
        name: &str,
        model: &Model,
        cfg: EnvConfig,
        ctrl: &mut dyn Controller,
        seed: u64,
    ) -> Result<Clip> {
        let robot = Robot::new(model)?;
        let mut env = Env::new(model, &robot, cfg)?;
        let trace = crate::rollout::run_episode_with(&mut env, ctrl, 0, seed, true)?;
        // The episode's own model: the terrain task draws its ground into it.
        let drawn = env.data().physics_model().try_clone()?;
        Clip::of_trace(name.to_string(), drawn, &trace)
    }

    /// Episode `episode` (counted from 0 in file order, as `compare` reads
    /// them) of the log `path`, drawn on the MJCF the log carries, or on
    /// the MJCF file `model` when given. On the terrain task the episode's
    /// ground is not in the log, but is drawn again
    /// from the episode's seed with the environment the log recorded.
    /// Refuses (one line) a log that is not one, an episode out of range, a
    /// log without body poses, and a model whose bodies are not the logged
    /// ones.
    pub fn from_log(path: &Path, episode: usize, model: Option<&Path>) -> Result<Clip> {
        let shown = path.display();
        let bytes = crate::log::reader::read_log_bytes(path)?;
        let run = crate::log::reader::read_bytes(&bytes).map_err(|e| e.context(&shown))?;
        let n = run.traces.len();
        if episode >= n {
            return Err(Error::invalid(
                &["episode"],
                format!(
                    "`episode` {episode} is out of range: {shown} holds {n} complete episode{} (0 to {})",
                    if n == 1 { "" } else { "s" },
                    n - 1
                ),
            ));
        }
        let mut trace = run.traces[episode].clone();
        // The MJCF: the file given, or else the one attached to the log.
        let mjcf = match model {
            Some(p) => Mjcf::File(p),
            None => Mjcf::Attached(logged_mjcf(&bytes).ok_or_else(|| {
                Error::new(format!(
                    "{shown} carries no MJCF attachment: give the model's file"
                ))
            })?),
        };
        let attached = || format!("the MJCF attached to {shown}");
        let model = if run.task() == crate::env::Task::Terrain.name() {
            terrain_episode_model(&run, &trace, &mjcf, path).map_err(|e| e.context(&shown))?
        } else {
            match &mjcf {
                Mjcf::File(p) => Model::from_xml_file(p)?,
                Mjcf::Attached(text) => {
                    Model::from_xml_str(text).map_err(|e| Error::from(e).context(attached()))?
                }
            }
        };
        trace.poses = logged_poses(&bytes, &run.controller, episode, &model)
            .map_err(|e| e.context(&shown))?;
        if trace.poses.is_empty() {
            return Err(Error::new(format!(
                "{shown}: episode {episode} has no body poses (/{}/tf): nothing to draw",
                run.controller
            )));
        }
        Clip::of_trace(run.controller.clone(), model, &trace).map_err(|e| e.context(&shown))
    }

    /// Duration of the clip (s): from its first sample to its last.
    pub fn duration(&self) -> f64 {
        match (self.times.first(), self.times.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// Every body's pose at sim time `t`, interpolated between the samples
    /// around it (positions linearly, orientations along the shorter arc,
    /// normalized); before the first sample the first, after the last the
    /// last (a finished episode holds its last frame).
    pub fn poses_at(&self, t: f64, out: &mut Vec<f64>) {
        let per = 7 * self.model.nbody();
        let i = self.times.partition_point(|&s| s <= t);
        out.clear();
        if i == 0 || i >= self.times.len() {
            let k = i.clamp(1, self.times.len()) - 1;
            out.extend_from_slice(&self.poses[k * per..(k + 1) * per]);
            return;
        }
        let (t0, t1) = (self.times[i - 1], self.times[i]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let a = &self.poses[(i - 1) * per..i * per];
        let b = &self.poses[i * per..(i + 1) * per];
        for (pa, pb) in a.chunks_exact(7).zip(b.chunks_exact(7)) {
            for k in 0..3 {
                out.push(pa[k] + w * (pb[k] - pa[k]));
            }
            let dot: f64 = (3..7).map(|k| pa[k] * pb[k]).sum();
            let sign = if dot < 0.0 { -1.0 } else { 1.0 };
            let q: Vec<f64> = (3..7).map(|k| pa[k] + w * (sign * pb[k] - pa[k])).collect();
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            out.extend(q.iter().map(|v| if norm > 0.0 { v / norm } else { *v }));
        }
    }
}

/// Where a logged episode's MJCF comes from.
enum Mjcf<'a> {
    /// The file the user named.
    File(&'a Path),
    /// The text attached to the log (the file the run simulated).
    Attached(String),
}

/// The model of `trace`'s episode of the terrain-task `run` (logged in
/// `log`): the terrain model of `mjcf`, its ground drawn as the episode's
/// reset drew it (from the environment in the log's parameters and the
/// episode's seed).
fn terrain_episode_model(
    run: &crate::log::Run,
    trace: &Trace,
    mjcf: &Mjcf<'_>,
    log: &Path,
) -> Result<Model> {
    let params: serde_json::Value = run
        .metadata
        .get(crate::log::format::meta::run::PARAMETERS)
        .and_then(|p| serde_json::from_str(p).ok())
        .unwrap_or_default();
    let cfg: EnvConfig = serde_json::from_value(params["env"].clone()).map_err(|e| {
        Error::new(format!(
            "its parameters hold no environment to draw the ground with: {e}"
        ))
    })?;
    let model = match mjcf {
        Mjcf::File(p) => crate::env::terrain::task_model(p, &cfg)?,
        Mjcf::Attached(text) => {
            crate::env::terrain::model_from_text(text, log, &crate::env::terrain::Source::Generated)
                .map_err(|e| e.context("the MJCF attached to the log"))?
        }
    };
    let robot = Robot::new(&model)?;
    let mut env = Env::new(&model, &robot, cfg)?;
    env.reset(crate::env::Start::Seed(trace.seed))?;
    Ok(env.data().physics_model().try_clone()?)
}

/// The MJCF text attached to a log (the file the run simulated).
fn logged_mjcf(bytes: &[u8]) -> Option<String> {
    records(bytes).map_while(|r| r.ok()).find_map(|r| match r {
        Record::Attachment { header, data, .. } if header.name == attachment::NAME => {
            String::from_utf8(data.into_owned()).ok()
        }
        _ => None,
    })
}

/// `foxglove.FrameTransforms` as the writer writes it: the fields read back.
#[derive(Deserialize)]
struct Transforms {
    transforms: Vec<Transform>,
}

#[derive(Deserialize)]
struct Transform {
    child_frame_id: String,
    translation: Xyz,
    rotation: Xyzw,
}

#[derive(Deserialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
struct Xyzw {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// The start of an episode in `/{controller}/event`: only its kind is read.
#[derive(Deserialize)]
struct EventKind {
    kind: String,
}

/// The poses of episode `episode` (the `episode`-th episode start in file
/// order) of `controller` in the log `bytes`, as [`Trace::poses`] holds them
/// for `model` (the world's pose, body 0, is the origin); empty when the
/// log has none. Each message must name the model's bodies in order.
fn logged_poses(bytes: &[u8], controller: &str, episode: usize, model: &Model) -> Result<Vec<f64>> {
    let (tf, event) = (topic::tf(controller), topic::event(controller));
    let frames: Vec<String> = (1..model.nbody())
        .map(|b| crate::log::scene::frame(model, controller, b))
        .collect();
    let mut channels: HashMap<u16, bool> = HashMap::new();
    let mut starts = 0usize;
    let mut poses = Vec::new();
    for record in records(bytes) {
        let Ok(record) = record else { break };
        match record {
            Record::Channel(c) if c.topic == tf => {
                channels.insert(c.id, true);
            }
            Record::Channel(c) if c.topic == event => {
                channels.insert(c.id, false);
            }
            Record::Message { header, data } => match channels.get(&header.channel_id) {
                Some(false) => {
                    let e: EventKind = serde_json::from_slice(&data)
                        .map_err(|e| Error::new(format!("bad event message: {e}")))?;
                    if e.kind == "episode_start" {
                        starts += 1;
                        if starts > episode + 1 {
                            break;
                        }
                    }
                }
                Some(true) if starts == episode + 1 => {
                    let m: Transforms = serde_json::from_slice(&data)
                        .map_err(|e| Error::new(format!("bad /{controller}/tf message: {e}")))?;
                    if m.transforms.len() != frames.len()
                        || m.transforms
                            .iter()
                            .zip(&frames)
                            .any(|(t, f)| &t.child_frame_id != f)
                    {
                        return Err(Error::new(format!(
                            "its bodies ({} frames from {}) are not the model's ({} bodies from {})",
                            m.transforms.len(),
                            m.transforms.first().map_or("-", |t| t.child_frame_id.as_str()),
                            frames.len(),
                            frames.first().map_or("-", String::as_str)
                        )));
                    }
                    poses.extend_from_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
                    for t in &m.transforms {
                        let (p, q) = (&t.translation, &t.rotation);
                        poses.extend_from_slice(&[p.x, p.y, p.z, q.w, q.x, q.y, q.z]);
                    }
                }
                _ => {}
            },
            _ => {}
        }
    }
    Ok(poses)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_between_samples_are_interpolated_and_the_last_is_held() {
        let model =
            Model::from_xml_file(concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml")).unwrap();
        let per = 7 * model.nbody();
        let mut poses = vec![0.0; 2 * per];
        // Body 1 goes from x = 0 to x = 1 and turns 90° about z.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for (s, (x, q)) in [(0.0, [1.0, 0.0, 0.0, 0.0]), (1.0, [h, 0.0, 0.0, h])]
            .iter()
            .enumerate()
        {
            for b in 0..model.nbody() {
                poses[s * per + 7 * b..s * per + 7 * b + 7]
                    .copy_from_slice(&[*x, 0.0, 0.0, q[0], q[1], q[2], q[3]]);
            }
        }
        let clip = Clip {
            name: "t".into(),
            root: 1,
            times: vec![0.0, 0.5],
            poses,
            ending: None,
            model,
        };
        let mut out = Vec::new();
        clip.poses_at(0.25, &mut out);
        assert!((out[7] - 0.5).abs() < 1e-12, "{:?}", &out[7..14]);
        let half = (std::f64::consts::PI / 8.0).cos();
        assert!((out[10] - half).abs() < 1e-2, "{:?}", &out[7..14]);
        clip.poses_at(9.0, &mut out);
        assert_eq!(out[7], 1.0);
        clip.poses_at(-1.0, &mut out);
        assert_eq!(out[7], 0.0);
        assert_eq!(clip.duration(), 0.5);
    }
}
