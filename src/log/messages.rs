//! The JSON messages of the log, as serde types shared by the writer and the reader.

use crate::env::terrain::Ground;
use crate::env::{Observation, Push, JOINTS};
use crate::rollout::{Event, Sample};
use serde::ser::{SerializeStruct, Serializer};
use serde::{Deserialize, Deserializer, Serialize};

/// A number that may have been written as `null` (non-finite): read back as NaN.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// NaN, for a field that older logs do not have.
fn nan() -> f64 {
    f64::NAN
}

/// One `/{c}/state` message: a [`Sample`] and its episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateMsg {
    pub t: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub x: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub x_dot: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub theta: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub theta_dot: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub phi: f64,
    /// `phi` made continuous through ±π over the episode, for plotting (see [`Unwrap`]).
    #[serde(deserialize_with = "nan_if_null", default = "nan")]
    pub phi_unwrapped: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub phi_dot: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub contact_force: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub action: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub reward: f64,
    /// Actuator energy of the step (J); NaN in logs written before it was recorded.
    #[serde(deserialize_with = "nan_if_null", default = "nan")]
    pub actuator_energy: f64,
    /// Largest |hip torque| during the step (N·m); NaN in older logs.
    #[serde(deserialize_with = "nan_if_null", default = "nan")]
    pub peak_hip_torque: f64,
    /// The joints mode's eight servo targets in [−1, 1] (hips fl, fr, hl,
    /// hr, then knees); absent in the 1-D mode, whose `action` is its one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<[f64; JOINTS]>,
    pub episode: usize,
}

impl StateMsg {
    /// The message of sample `s` of `episode`, whose roll `unwrap` makes continuous.
    pub fn new(s: &Sample, episode: usize, unwrap: &mut Unwrap) -> StateMsg {
        let o = &s.obs;
        StateMsg {
            t: s.t,
            x: o.x,
            x_dot: o.x_dot,
            theta: o.theta,
            theta_dot: o.theta_dot,
            phi: o.phi,
            phi_unwrapped: unwrap.next(o.phi),
            phi_dot: o.phi_dot,
            contact_force: o.contact_force,
            action: s.action,
            reward: s.reward,
            actuator_energy: s.actuator_energy_j,
            peak_hip_torque: s.peak_hip_torque_nm,
            joints: s.joints,
            episode,
        }
    }

    pub fn sample(&self) -> Sample {
        Sample {
            t: self.t,
            obs: Observation {
                x: self.x,
                x_dot: self.x_dot,
                theta: self.theta,
                theta_dot: self.theta_dot,
                phi: self.phi,
                phi_dot: self.phi_dot,
                contact_force: self.contact_force,
            },
            action: self.action,
            joints: self.joints,
            reward: self.reward,
            actuator_energy_j: self.actuator_energy,
            peak_hip_torque_nm: self.peak_hip_torque,
        }
    }
}

/// Makes one episode's roll continuous: φ lives in (−π, π] and jumps by 2π
/// when the robot stands (±π); the unwrapped roll adds up the changes, each
/// taken as the shorter way round. Starts with the first finite roll.
#[derive(Debug, Clone, Copy, Default)]
pub struct Unwrap {
    /// The last finite roll and its unwrapped value.
    last: Option<(f64, f64)>,
}

impl Unwrap {
    /// The unwrapped value of the next roll `phi` (NaN for a non-finite one,
    /// which the next finite roll skips over).
    pub fn next(&mut self, phi: f64) -> f64 {
        if !phi.is_finite() {
            return f64::NAN;
        }
        let tau = std::f64::consts::TAU;
        let u = match self.last {
            None => phi,
            Some((prev, u)) => {
                u + (phi - prev + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI
            }
        };
        self.last = Some((phi, u));
        u
    }
}

/// A u64 written as a decimal string (JavaScript's numbers hold only 53 bits);
/// a plain number, as older logs have it, is read too.
mod u64_string {
    use serde::de::{self, Deserializer, Visitor};
    use serde::Serializer;

    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(v)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = u64;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a u64 as a decimal string or a number")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
                Ok(v)
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<u64, E> {
                v.parse().map_err(|_| E::custom(format!("bad seed '{v}'")))
            }
        }
        d.deserialize_any(V)
    }
}

/// What a `/{c}/event` message says happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    EpisodeStart {
        #[serde(with = "u64_string")]
        seed: u64,
        /// Absent (older logs: `null`) when the episode has no push.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        push: Option<Push>,
        /// The terrain task's ground of the episode (absent on the other tasks).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ground: Option<Ground>,
    },
    PushStart {
        force_n: f64,
    },
    PushEnd,
    Recovered {
        since: f64,
    },
    Truncated,
    Unstable {
        detail: String,
    },
}

/// One `/{c}/event` message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventMsg {
    pub t: f64,
    pub episode: usize,
    #[serde(flatten)]
    pub kind: EventKind,
}

impl EventMsg {
    /// The message for a trace's event.
    pub fn new(e: &Event, episode: usize) -> EventMsg {
        let kind = match e {
            Event::PushStart { force_n, .. } => EventKind::PushStart { force_n: *force_n },
            Event::PushEnd { .. } => EventKind::PushEnd,
            Event::Recovered { since, .. } => EventKind::Recovered { since: *since },
            Event::Truncated { .. } => EventKind::Truncated,
            Event::Unstable { detail, .. } => EventKind::Unstable {
                detail: detail.clone(),
            },
        };
        EventMsg {
            t: e.t(),
            episode,
            kind,
        }
    }

    /// The trace event this message stands for (None for `episode_start`).
    pub fn event(&self) -> Option<Event> {
        let t = self.t;
        Some(match &self.kind {
            EventKind::EpisodeStart { .. } => return None,
            EventKind::PushStart { force_n } => Event::PushStart {
                t,
                force_n: *force_n,
            },
            EventKind::PushEnd => Event::PushEnd { t },
            EventKind::Recovered { since } => Event::Recovered { t, since: *since },
            EventKind::Truncated => Event::Truncated { t },
            EventKind::Unstable { detail } => Event::Unstable {
                t,
                detail: detail.clone(),
            },
        })
    }

    /// The event ends its episode.
    pub fn terminal(&self) -> bool {
        matches!(
            self.kind,
            EventKind::Recovered { .. } | EventKind::Truncated | EventKind::Unstable { .. }
        )
    }
}

/// Foxglove's `time`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Time {
        Time {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Body poses are for drawing only: single precision is plenty, and halves
/// the digits to format and compress.
#[derive(Serialize)]
struct Vector3 {
    x: f32,
    y: f32,
    z: f32,
}

#[derive(Serialize)]
struct Quaternion {
    x: f32,
    y: f32,
    z: f32,
    w: f32,
}

#[derive(Serialize)]
struct FrameTransform<'a> {
    timestamp: Time,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: Vector3,
    rotation: Quaternion,
}

/// A `foxglove.FrameTransforms` message for one sample, serialized straight
/// from the trace's poses (no intermediate allocation).
pub struct TfView<'a> {
    pub timestamp: Time,
    pub parent: &'a str,
    /// Frame names of bodies 1.. (body 0, the world, is the parent).
    pub frames: &'a [String],
    /// The sample's poses: `nbody × 7` (position xyz, quaternion wxyz), body 0 first.
    pub poses: &'a [f64],
}

impl Serialize for TfView<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        struct List<'b>(&'b TfView<'b>);
        impl Serialize for List<'_> {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                let v = self.0;
                s.collect_seq(v.frames.iter().zip(v.poses.chunks_exact(7).skip(1)).map(
                    |(name, p)| FrameTransform {
                        timestamp: v.timestamp,
                        parent_frame_id: v.parent,
                        child_frame_id: name,
                        translation: Vector3 {
                            x: p[0] as f32,
                            y: p[1] as f32,
                            z: p[2] as f32,
                        },
                        rotation: Quaternion {
                            x: p[4] as f32,
                            y: p[5] as f32,
                            z: p[6] as f32,
                            w: p[3] as f32,
                        },
                    },
                ))
            }
        }
        let mut st = s.serialize_struct("FrameTransforms", 1)?;
        st.serialize_field("transforms", &List(self))?;
        st.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_unwrapped_roll_is_continuous_through_pi() {
        let mut u = Unwrap::default();
        // Rolling over +π: φ wraps to −π, the unwrapped roll goes on above π.
        let seen: Vec<f64> = [3.0, PI, -3.1, f64::NAN, -3.0]
            .iter()
            .map(|&p| u.next(p))
            .collect();
        assert_eq!(seen[0], 3.0);
        assert!((seen[1] - PI).abs() < 1e-12);
        assert!((seen[2] - (2.0 * PI - 3.1)).abs() < 1e-12, "{seen:?}");
        assert!(seen[3].is_nan());
        assert!((seen[4] - (2.0 * PI - 3.0)).abs() < 1e-12, "{seen:?}");
    }

    #[test]
    fn seeds_are_written_as_strings_and_older_numbers_still_read() {
        let seed = 3_203_889_483_597_872_772_u64;
        let msg = EventMsg {
            t: 0.0,
            episode: 1,
            kind: EventKind::EpisodeStart {
                seed,
                push: None,
                ground: None,
            },
        };
        let text = serde_json::to_string(&msg).unwrap();
        assert_eq!(
            text,
            r#"{"t":0.0,"episode":1,"kind":"episode_start","seed":"3203889483597872772"}"#
        );
        assert_eq!(serde_json::from_str::<EventMsg>(&text).unwrap(), msg);
        let old = r#"{"t":0.0,"episode":1,"kind":"episode_start","seed":3203889483597872772,"push":null}"#;
        assert_eq!(serde_json::from_str::<EventMsg>(old).unwrap(), msg);
        let bad = r#"{"t":0.0,"episode":1,"kind":"episode_start","seed":"12x"}"#;
        assert!(serde_json::from_str::<EventMsg>(bad).is_err());
    }
}
