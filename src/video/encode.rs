//! ffmpeg (Debian's) as the encoder: raw RGB frames through a pipe into an
//! MP4 (libx264, yuv420p) or an animated GIF (one palette for the whole
//! video: `palettegen`, then `paletteuse`).

use super::spec::Format;
use crate::error::{io_cause, Error, Result};
use std::io::{Read, Write};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::thread::JoinHandle;

/// The program run: found on `PATH`.
pub const FFMPEG: &str = "ffmpeg";

/// An ffmpeg process writing one video file from the frames it is given.
pub struct Encoder {
    child: Child,
    stdin: Option<ChildStdin>,
    /// Collects ffmpeg's stderr (so a full pipe never blocks it).
    stderr: Option<JoinHandle<Vec<u8>>>,
    frame_bytes: usize,
}

/// ffmpeg's arguments for `format` (after the raw input's).
fn output_args(format: Format) -> Vec<&'static str> {
    match format {
        Format::Mp4 => vec![
            "-c:v", "libx264", "-preset", "superfast", "-crf", "23", "-pix_fmt", "yuv420p",
            "-movflags", "+faststart",
        ],
        Format::Gif => vec![
            "-filter_complex",
            "[0:v]split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse=dither=bayer:bayer_scale=4:diff_mode=rectangle",
            "-loop", "0",
        ],
    }
}

impl Encoder {
    /// Starts ffmpeg writing `out` (any name: the container is `format`'s)
    /// from `width × height` RGB frames at `fps` frames per second.
    pub fn start(
        out: &Path,
        format: Format,
        width: usize,
        height: usize,
        fps: u32,
    ) -> Result<Encoder> {
        let size = format!("{width}x{height}");
        let rate = fps.to_string();
        let mut cmd = Command::new(FFMPEG);
        cmd.args(["-hide_banner", "-loglevel", "error", "-nostats"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-video_size", &size])
            .args(["-framerate", &rate, "-i", "pipe:0", "-an"])
            .args(output_args(format))
            .args(["-f", format.muxer(), "-y"])
            .arg(out)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            // Its own process group: a Ctrl-C reaches this program, which
            // stops and removes the file, rather than ffmpeg halfway.
            .process_group(0);
        let mut child = cmd.spawn().map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                Error::new(format!(
                    "{FFMPEG} is not installed (not found on PATH): install Debian's ffmpeg (apt-get install ffmpeg; scripts/setup.sh does)"
                ))
            } else {
                Error::new(format!("cannot start {FFMPEG}: {}", io_cause(&e)))
            }
        })?;
        let stdin = child.stdin.take();
        let stderr = child.stderr.take().map(|mut s| {
            std::thread::spawn(move || {
                let mut buf = Vec::new();
                let _ = s.read_to_end(&mut buf);
                buf
            })
        });
        Ok(Encoder {
            child,
            stdin,
            stderr,
            frame_bytes: width * height * 3,
        })
    }

    /// Sends one frame (RGB, top row first).
    pub fn frame(&mut self, rgb: &[u8]) -> Result<()> {
        if rgb.len() != self.frame_bytes {
            return Err(Error::new(format!(
                "a frame of {} bytes where {} were expected",
                rgb.len(),
                self.frame_bytes
            )));
        }
        let sent = match self.stdin.as_mut() {
            Some(s) => s.write_all(rgb),
            None => Err(std::io::ErrorKind::BrokenPipe.into()),
        };
        match sent {
            Ok(()) => Ok(()),
            // ffmpeg stopped reading: its own words say why.
            Err(e) => Err(self.failure().unwrap_or_else(|| {
                Error::new(format!("cannot send a frame to {FFMPEG}: {}", io_cause(&e)))
            })),
        }
    }

    /// Ends the input and waits for ffmpeg to write the file.
    pub fn finish(mut self) -> Result<()> {
        drop(self.stdin.take());
        match self.failure() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Waits for ffmpeg to exit: `None` if it succeeded, else the error with
    /// the last line it wrote to stderr.
    fn failure(&mut self) -> Option<Error> {
        drop(self.stdin.take());
        let status = self.child.wait();
        let stderr = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        let last = String::from_utf8_lossy(&stderr)
            .lines()
            .map(str::trim)
            .rfind(|l| !l.is_empty())
            .unwrap_or("")
            .to_string();
        match status {
            Ok(s) if s.success() => None,
            Ok(s) => Some(Error::new(format!(
                "{FFMPEG} failed ({s}){}",
                if last.is_empty() {
                    String::new()
                } else {
                    format!(": {last}")
                }
            ))),
            Err(e) => Some(Error::new(format!(
                "cannot wait for {FFMPEG}: {}",
                io_cause(&e)
            ))),
        }
    }
}

impl Drop for Encoder {
    /// An encoder given up (an error before the last frame) stops ffmpeg.
    fn drop(&mut self) {
        if self.stdin.is_some() {
            drop(self.stdin.take());
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
