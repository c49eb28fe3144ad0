//! Videos of episodes, drawn by MuJoCo's own renderer offscreen
//! ([`crate::sim::Renderer`], OSMesa) and encoded by ffmpeg: an MP4 or an
//! animated GIF of one episode, or of several side by side, each panel with
//! its controller's name and its clock (`docs/video.md`).
//!
//! [`Clip`] is one episode's poses (from a log, [`Clip::from_log`], or from
//! running a controller, [`Clip::run`]); [`write()`] draws the clips frame by
//! frame at the video's rate of simulated time and pipes the frames to
//! ffmpeg ([`encode`]), into a temporary file renamed over the target only
//! when the video is complete.

pub mod clip;
pub mod encode;
pub mod spec;

pub use clip::{Clip, Ending};
pub use spec::{Camera, Format, Settings};

use crate::error::{Error, Result};
use crate::sim::{Data, Renderer, View};
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

/// What [`write()`] made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Written {
    /// Frames in the video.
    pub frames: usize,
    /// Its width: all panels side by side (pixels).
    pub width: usize,
    /// Its height (pixels).
    pub height: usize,
    /// Simulated time it shows (s): the longest clip's.
    pub duration_s: f64,
    /// Wall-clock time spent drawing and encoding (s).
    pub wall_s: f64,
}

impl Written {
    /// Simulated seconds shown per wall-clock second spent making the video
    /// (≥ 1: faster than real time).
    pub fn real_time_factor(&self) -> f64 {
        self.duration_s / self.wall_s.max(1e-9)
    }
}

/// One panel being drawn: its clip, renderer, state and camera.
struct Panel<'c> {
    clip: &'c Clip,
    renderer: Renderer,
    data: Data<'c>,
    camera: Option<usize>,
}

/// How many frames a video of `duration_s` seconds at `fps` has: one at
/// each multiple of 1/fps from 0 to the duration (so duration × fps + 1).
pub fn frame_count(duration_s: f64, fps: u32) -> usize {
    (duration_s.max(0.0) * fps as f64 + 1e-9).floor() as usize + 1
}

/// Writes the video of `clips` side by side (one panel each, in order) to
/// `target` (already checked against [`crate::files::output_target`]'s
/// rule by the caller, its format from its extension) with `settings`;
/// `progress` is told each frame done (frames done, of all) and may stop
/// the video (`Break`: nothing is written). Frame `k` shows every clip at
/// `k / fps` seconds after its first sample; a clip that has ended holds
/// its last frame. The file is written to a temporary name next to
/// `target` and renamed only when ffmpeg has finished it; on any error it
/// is removed.
pub fn write(
    clips: &[Clip],
    settings: &Settings,
    target: &Path,
    progress: &mut dyn FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<Written> {
    if clips.is_empty() {
        return Err(Error::new("no episode to draw"));
    }
    let format = Format::of(target)?;
    settings.validate(format, clips.len())?;
    let (w, h) = (settings.width, settings.height);
    let mut panels = clips
        .iter()
        .map(|clip| panel(clip, settings))
        .collect::<Result<Vec<_>>>()?;
    let duration_s = clips.iter().map(Clip::duration).fold(0.0, f64::max);
    let frames = frame_count(duration_s, settings.fps);
    let width = w * clips.len();
    let started = Instant::now();
    crate::files::write_via_temp(target, |tmp| {
        let mut enc = encode::Encoder::start(tmp, format, width, h, settings.fps)?;
        let mut frame = vec![0u8; width * h * 3];
        let mut poses = Vec::new();
        for k in 0..frames {
            let tau = k as f64 / settings.fps as f64;
            for (i, p) in panels.iter_mut().enumerate() {
                let image = draw(p, tau, settings, &mut poses)?;
                for (row, src) in image.chunks_exact(w * 3).enumerate() {
                    let at = (row * width + i * w) * 3;
                    frame[at..at + w * 3].copy_from_slice(src);
                }
            }
            enc.frame(&frame)?;
            if progress(k + 1, frames).is_break() {
                return Err(Error::new("interrupted"));
            }
        }
        enc.finish()
    })?;
    Ok(Written {
        frames,
        width,
        height: h,
        duration_s,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The panel of `clip`: a renderer of its model and a state to pose.
fn panel<'c>(clip: &'c Clip, settings: &Settings) -> Result<Panel<'c>> {
    let renderer = Renderer::new(
        &clip.model,
        settings.width,
        settings.height,
        settings.shadows,
    )?;
    let mut data = Data::new(&clip.model)?;
    // Everything fixed in the world (floor, lights, terrain) placed once.
    data.forward()?;
    let camera = match &settings.camera {
        Camera::Named(name) => {
            Some(crate::sim::camera_id(&clip.model, name)?.ok_or_else(|| {
                Error::invalid(
                    &["camera"],
                    format!(
                        "`camera` '{name}': the model of {} has no camera of that name",
                        clip.name
                    ),
                )
            })?)
        }
        Camera::Track { .. } => None,
    };
    Ok(Panel {
        clip,
        renderer,
        data,
        camera,
    })
}

/// Draws panel `p` at `tau` seconds into its clip, a frame of a video of
/// `settings`; returns its image.
fn draw<'p>(
    p: &'p mut Panel<'_>,
    tau: f64,
    settings: &Settings,
    poses: &mut Vec<f64>,
) -> Result<&'p [u8]> {
    let clip = p.clip;
    let t0 = clip.times.first().copied().unwrap_or(0.0);
    let t = t0 + tau.min(clip.duration());
    clip.poses_at(t, poses);
    p.data.set_body_poses(poses)?;
    let view = match (&settings.camera, p.camera) {
        (_, Some(id)) => View::Fixed(id),
        (
            Camera::Track {
                distance,
                azimuth,
                elevation,
            },
            None,
        ) => {
            let r = 7 * clip.root;
            View::Orbit {
                lookat: [poses[r], poses[r + 1], poses[r + 2]],
                distance: *distance,
                azimuth: *azimuth,
                elevation: *elevation,
            }
        }
        (Camera::Named(_), None) => unreachable!("a named camera is resolved in `panel`"),
    };
    // The last frame of a clip (the next would be past its end) says how it ended.
    let last = tau + 1.0 / settings.fps as f64 > clip.duration() + 1e-9;
    let (titles, values) = caption(clip, t, last);
    Ok(p.renderer.render(&mut p.data, &view, (&titles, &values))?)
}

/// The panel's caption at sim time `t`: the controller's name and the
/// clock, and once the episode is over (its last sample `finished`) how it
/// ended (a recovery with its adjustment time, the start of the hold that
/// ended it).
fn caption(clip: &Clip, t: f64, finished: bool) -> (String, String) {
    let mut titles = clip.name.clone();
    let mut values = format!("t = {t:.2} s");
    if let Some(end) = clip.ending.filter(|_| finished) {
        let (what, at) = match end {
            Ending::Recovered { since, .. } => ("recovered", since),
            Ending::Truncated(at) => ("not recovered", at),
            Ending::Unstable(at) => ("unstable", at),
        };
        titles.push_str(&format!("\n{what}"));
        values.push_str(&format!("\nat {at:.2} s"));
    }
    (titles, values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_video_has_a_frame_at_each_step_of_its_rate_ends_included() {
        assert_eq!(frame_count(20.0, 30), 601);
        assert_eq!(frame_count(0.0, 30), 1);
        assert_eq!(frame_count(1.0 - 1e-12, 10), 11);
        assert_eq!(frame_count(0.95, 10), 10);
    }

    #[test]
    fn a_finished_episode_says_how_it_ended() {
        let model = crate::sim::Model::from_xml_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/mjcf/robot.xml"
        ))
        .unwrap();
        let clip = Clip {
            name: "pid".into(),
            root: 1,
            times: vec![0.0, 11.7],
            poses: Vec::new(),
            ending: Some(Ending::Recovered {
                t: 11.72,
                since: 10.4,
            }),
            model,
        };
        assert_eq!(
            caption(&clip, 3.0, false),
            ("pid".into(), "t = 3.00 s".into())
        );
        assert_eq!(
            caption(&clip, 11.7, true),
            ("pid\nrecovered".into(), "t = 11.70 s\nat 10.40 s".into())
        );
    }
}
