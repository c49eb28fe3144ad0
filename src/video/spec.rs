//! What a video is asked to be: its container (from the output's name), its
//! size, frame rate and camera, checked once before any work.

use crate::error::{Error, Result};
use std::path::Path;

/// The container and codec, chosen by the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.mp4`: H.264 (libx264), yuv420p, which every player and browser plays.
    Mp4,
    /// `.gif`: an animated GIF with one palette made for the whole video
    /// (ffmpeg's `palettegen`/`paletteuse`).
    Gif,
}

impl Format {
    /// The format of the output `path` by its extension (case ignored), or a
    /// one-line refusal naming the ones known.
    pub fn of(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("mp4") => Ok(Format::Mp4),
            Some("gif") => Ok(Format::Gif),
            Some(e) => Err(Error::new(format!(
                "{}: unknown video extension '.{e}': write .mp4 or .gif",
                path.display()
            ))),
            None => Err(Error::new(format!(
                "{}: no extension: write .mp4 or .gif",
                path.display()
            ))),
        }
    }

    /// ffmpeg's name of the container (its `-f`).
    pub fn muxer(self) -> &'static str {
        match self {
            Format::Mp4 => "mp4",
            Format::Gif => "gif",
        }
    }
}

/// Where the camera looks from.
#[derive(Debug, Clone, PartialEq)]
pub enum Camera {
    /// Follows the robot's root body (the one with the free joint), from
    /// `distance` metres, at `azimuth` and `elevation` degrees (MuJoCo's
    /// free camera: azimuth 90 looks along +y, negative elevations look down).
    Track {
        distance: f64,
        azimuth: f64,
        elevation: f64,
    },
    /// The model's camera of this name (`<camera name=…>` in the MJCF).
    Named(String),
}

impl std::fmt::Display for Camera {
    /// `distance,azimuth,elevation`, or the camera's name.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Camera::Track {
                distance,
                azimuth,
                elevation,
            } => write!(f, "{distance},{azimuth},{elevation}"),
            Camera::Named(name) => write!(f, "{name}"),
        }
    }
}

impl Default for Camera {
    /// Looking along the shell's long axis (+x), so its roll is seen
    /// face on, from 3 m and 30° above (the floor then fills the frame).
    fn default() -> Camera {
        Camera::Track {
            distance: 3.0,
            azimuth: 0.0,
            elevation: -30.0,
        }
    }
}

/// Smallest side of a panel (pixels): MuJoCo's overlay text needs room.
pub const MIN_SIDE: usize = 16;
/// Largest side of a panel (pixels): 4K.
pub const MAX_SIDE: usize = 3840;
/// Largest width of a whole frame, all panels side by side (pixels).
pub const MAX_FRAME_WIDTH: usize = 7680;
/// Highest frame rate of an MP4 (frames per second).
pub const MAX_FPS: u32 = 120;
/// Highest frame rate of a GIF: its frame delays are in hundredths of a
/// second and players slow anything shorter than 2 down to 10.
pub const MAX_GIF_FPS: u32 = 50;

/// A video's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Width of each panel (pixels); panels sit side by side, so the video
    /// is this times the number of episodes wide.
    pub width: usize,
    /// Height of the video (pixels).
    pub height: usize,
    /// Frames per second of the video (frames are taken at this rate of
    /// simulated time: the video plays in real time).
    pub fps: u32,
    /// The camera.
    pub camera: Camera,
    /// Draw MuJoCo's shadows: they double a software-rendered frame's cost
    /// (`docs/video.md`), so they are off unless asked for.
    pub shadows: bool,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings {
            width: 640,
            height: 480,
            fps: 30,
            camera: Camera::default(),
            shadows: false,
        }
    }
}

impl Settings {
    /// Refuses settings no video can have: a side of 0 or beyond
    /// [`MAX_SIDE`], a frame of `panels` panels wider than
    /// [`MAX_FRAME_WIDTH`], an odd side in an MP4 (yuv420p halves both),
    /// a frame rate of 0 or above the format's highest, a camera distance
    /// that is not positive or angles that are not finite.
    pub fn validate(&self, format: Format, panels: usize) -> Result<()> {
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if !(MIN_SIDE..=MAX_SIDE).contains(&v) {
                return Err(Error::invalid(
                    &[name],
                    format!("`{name}` must be from {MIN_SIDE} to {MAX_SIDE} pixels, got {v}"),
                ));
            }
            if format == Format::Mp4 && v % 2 == 1 {
                return Err(Error::invalid(
                    &[name],
                    format!("`{name}` must be even in an MP4 (yuv420p), got {v}"),
                ));
            }
        }
        if self.width * panels.max(1) > MAX_FRAME_WIDTH {
            return Err(Error::invalid(
                &["width"],
                format!(
                    "{panels} panels of `width` {} make a frame {} pixels wide, more than {MAX_FRAME_WIDTH}",
                    self.width,
                    self.width * panels
                ),
            ));
        }
        let max_fps = match format {
            Format::Mp4 => MAX_FPS,
            Format::Gif => MAX_GIF_FPS,
        };
        if self.fps == 0 || self.fps > max_fps {
            return Err(Error::invalid(
                &["fps"],
                format!(
                    "`fps` must be from 1 to {max_fps} for {}, got {}",
                    match format {
                        Format::Mp4 => "an MP4",
                        Format::Gif => "a GIF",
                    },
                    self.fps
                ),
            ));
        }
        if let Camera::Track {
            distance,
            azimuth,
            elevation,
        } = self.camera
        {
            if !(distance.is_finite() && distance > 0.0 && distance <= 1000.0) {
                return Err(Error::invalid(
                    &["camera"],
                    format!("`camera`'s distance must be a positive number of metres up to 1000, got {distance}"),
                ));
            }
            if !(azimuth.is_finite() && elevation.is_finite() && elevation.abs() <= 90.0) {
                return Err(Error::invalid(
                    &["camera"],
                    format!("`camera`'s azimuth must be finite and its elevation within ±90 degrees, got {azimuth} and {elevation}"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_extension_picks_the_format_and_the_sizes_are_checked() {
        assert_eq!(Format::of(Path::new("a/b.MP4")).unwrap(), Format::Mp4);
        assert_eq!(Format::of(Path::new("b.gif")).unwrap(), Format::Gif);
        assert!(Format::of(Path::new("b.avi")).is_err());
        assert!(Format::of(Path::new("b")).is_err());
        let ok = Settings::default();
        ok.validate(Format::Mp4, 2).unwrap();
        let odd = Settings {
            width: 321,
            ..ok.clone()
        };
        assert_eq!(
            odd.validate(Format::Mp4, 1).unwrap_err().settings(),
            ["width"]
        );
        odd.validate(Format::Gif, 1).unwrap();
        let zero = Settings {
            fps: 0,
            ..ok.clone()
        };
        assert_eq!(
            zero.validate(Format::Mp4, 1).unwrap_err().settings(),
            ["fps"]
        );
        let fast_gif = Settings {
            fps: 60,
            ..ok.clone()
        };
        fast_gif.validate(Format::Mp4, 1).unwrap();
        assert!(fast_gif.validate(Format::Gif, 1).is_err());
        let wide = Settings {
            width: 3840,
            ..ok.clone()
        };
        assert!(wide.validate(Format::Mp4, 3).is_err());
        let tall = Settings { height: 0, ..ok };
        assert_eq!(
            tall.validate(Format::Mp4, 1).unwrap_err().settings(),
            ["height"]
        );
    }
}
