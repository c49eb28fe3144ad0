//! `shellflip render`: a video (MP4 or GIF) of a logged episode, of several
//! logs side by side, or of a controller run directly, drawn by MuJoCo's
//! renderer offscreen (`docs/video.md`).

use crate::env::Task;
use crate::error::{Error, Result};
use crate::registry::{factory_with, ControllerKind};
use crate::video::{Camera, Clip, Settings};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments of `shellflip render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// MCAP logs (`eval --log`), one panel each, side by side; or, with
    /// --controller, the robot's MJCF file.
    #[arg(required = true, value_name = "LOG.mcap|MJCF")]
    pub inputs: Vec<PathBuf>,
    /// The video to write: `.mp4` (H.264) or `.gif`.
    #[arg(long, value_name = "FILE.mp4|FILE.gif")]
    pub out: PathBuf,
    /// Which episode of each log, counted from 0 in file order.
    #[arg(long)]
    pub episode: Option<usize>,
    /// Draw the logs on this MJCF file instead of the one they carry.
    #[arg(long, value_name = "MJCF")]
    pub model: Option<PathBuf>,
    /// Run this controller on the MJCF given and film its episode.
    #[arg(long, value_enum)]
    pub controller: Option<ControllerKind>,
    /// Run directory of a trained policy (for --controller ddpg).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Seed of the run: the episode `eval --seed S` runs first.
    #[arg(long)]
    pub seed: Option<u64>,
    /// The task of the run (as `eval --task`).
    #[arg(long, value_parser = super::flags::task_parser())]
    pub task: Option<Task>,
    /// Width of each panel (pixels); the video is as many panels wide as it has episodes.
    #[arg(long, default_value_t = Settings::default().width)]
    pub width: usize,
    /// Height of the video (pixels).
    #[arg(long, default_value_t = Settings::default().height)]
    pub height: usize,
    /// Frames per second (of simulated time: the video plays in real time).
    #[arg(long, default_value_t = Settings::default().fps)]
    pub fps: u32,
    /// The camera: DISTANCE,AZIMUTH,ELEVATION (m, degrees) following the
    /// robot's shell, or the name of a camera of the model.
    #[arg(long, default_value_t = Settings::default().camera, value_parser = parse_camera)]
    pub camera: Camera,
    /// Draw MuJoCo's shadows (about twice the time a frame takes without).
    #[arg(long)]
    pub shadows: bool,
}

/// Parses `--camera`: three numbers are the tracking camera, anything else a camera's name.
pub fn parse_camera(s: &str) -> std::result::Result<Camera, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() == 3 {
        let nums: Vec<f64> = parts.iter().filter_map(|p| p.parse().ok()).collect();
        if let [distance, azimuth, elevation] = nums[..] {
            return Ok(Camera::Track {
                distance,
                azimuth,
                elevation,
            });
        }
    }
    if s.is_empty() || s.contains(',') {
        return Err(format!(
            "expected DISTANCE,AZIMUTH,ELEVATION (e.g. 3,0,-30) or a camera's name; got '{s}'"
        ));
    }
    Ok(Camera::Named(s.to_string()))
}

/// Set by Ctrl-C: the video stops and nothing is written.
static STOP: AtomicBool = AtomicBool::new(false);

/// Runs `shellflip render`.
pub fn run(args: Args) -> Result<()> {
    let settings = Settings {
        width: args.width,
        height: args.height,
        fps: args.fps,
        camera: args.camera.clone(),
        shadows: args.shadows,
    };
    let read = inputs(&args);
    let read: Vec<&Path> = read.iter().map(PathBuf::as_path).collect();
    let target = crate::files::output_target(&args.out, "--out", &read)?;
    let format = crate::video::Format::of(&args.out)?;
    let panels = if args.controller.is_some() {
        1
    } else {
        args.inputs.len()
    };
    settings.validate(format, panels)?;
    let clips = match args.controller {
        Some(kind) => vec![run_clip(&args, kind)?],
        None => log_clips(&args)?,
    };
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    let bar = indicatif::ProgressBar::new(0);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:28}] {pos}/{len} frames, {per_sec}, ETA {eta}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let mut progress = |done: usize, all: usize| {
        bar.set_length(all as u64);
        bar.set_position(done as u64);
        if STOP.load(Ordering::SeqCst) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let written = crate::video::write(&clips, &settings, &target, &mut progress);
    bar.finish_and_clear();
    let w = written?;
    crate::outln!(
        "wrote {}: {} frames of {}×{} at {} fps, {:.2} s of simulated time in {:.2} s ({:.2}× real time)",
        args.out.display(),
        w.frames,
        w.width,
        w.height,
        args.fps,
        w.duration_s,
        w.wall_s,
        w.real_time_factor()
    )
}

/// Every file the command reads (the output must be none of them).
fn inputs(args: &Args) -> Vec<PathBuf> {
    let mut v = args.inputs.clone();
    v.extend(args.model.clone());
    if let Some(dir) = &args.policy {
        v.extend(crate::rundir::run_files(dir));
    }
    v
}

/// The episode `--controller` runs on the MJCF given.
fn run_clip(args: &Args, kind: ControllerKind) -> Result<Clip> {
    let [mjcf] = &args.inputs[..] else {
        return Err(Error::new(format!(
            "--controller runs one MJCF file, not {} inputs",
            args.inputs.len()
        )));
    };
    if args.episode.is_some() || args.model.is_some() {
        return Err(Error::new(
            "--episode and --model are for logs; a run with --controller films its one episode on the MJCF given",
        ));
    }
    let (_, cfg) = crate::eval::task_env(args.task.unwrap_or_default(), None, None);
    let model = crate::env::terrain::task_model(mjcf, &cfg)?;
    let robot = crate::robot::Robot::new(&model)?;
    let factory = factory_with(
        kind,
        args.policy.as_deref(),
        &model,
        &robot,
        crate::control::mpc::MpcConfig::default(),
    )?;
    let mut ctrl = factory()?;
    let seed = crate::eval::episode_seed(args.seed.unwrap_or(0), 0);
    Clip::run(kind.name(), &model, cfg, ctrl.as_mut(), seed)
}

/// One clip per log given: the same episode of each.
fn log_clips(args: &Args) -> Result<Vec<Clip>> {
    if args.policy.is_some() || args.seed.is_some() || args.task.is_some() {
        return Err(Error::new(
            "--policy, --seed and --task are for a run with --controller; a log replays what it recorded",
        ));
    }
    let episode = args.episode.unwrap_or(0);
    let mut clips = Vec::with_capacity(args.inputs.len());
    for path in &args.inputs {
        if path.extension().is_some_and(|e| e == "xml") {
            return Err(Error::new(format!(
                "{} is an MJCF file: name the controller to run with --controller (or give MCAP logs)",
                path.display()
            )));
        }
        clips.push(Clip::from_log(path, episode, args.model.as_deref())?);
    }
    // Two logs of one controller: tell their panels apart by file name.
    let names: Vec<String> = clips.iter().map(|c| c.name.clone()).collect();
    for (clip, path) in clips.iter_mut().zip(&args.inputs) {
        if names.iter().filter(|n| **n == clip.name).count() > 1 {
            let stem = path.file_stem().unwrap_or_default().to_string_lossy();
            clip.name = format!("{} ({stem})", clip.name);
        }
    }
    Ok(clips)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// `shellflip render`'s flags alone.
    #[derive(clap::Parser)]
    struct Render {
        #[command(flatten)]
        args: Args,
    }

    #[test]
    fn every_setting_a_refusal_names_is_a_render_flag() {
        let longs: Vec<String> = Render::command()
            .get_arguments()
            .filter_map(|a| a.get_long())
            .map(|l| format!("--{l}"))
            .collect();
        let ok = Settings::default();
        let refused = [
            Settings {
                width: 0,
                ..ok.clone()
            },
            Settings {
                height: 5000,
                ..ok.clone()
            },
            Settings {
                fps: 0,
                ..ok.clone()
            },
            Settings {
                camera: Camera::Track {
                    distance: -1.0,
                    azimuth: 0.0,
                    elevation: 0.0,
                },
                ..ok
            },
        ];
        for s in refused {
            let err = s.validate(crate::video::Format::Mp4, 1).unwrap_err();
            for field in err.settings() {
                let flag = super::super::flags::flag(field);
                assert!(longs.contains(&flag), "{field}: no {flag}");
            }
        }
        assert!(longs.contains(&"--episode".to_string()));
    }

    #[test]
    fn the_camera_is_three_numbers_or_a_name() {
        let c = parse_camera("2.5, 90, -10").unwrap();
        assert_eq!(
            c,
            Camera::Track {
                distance: 2.5,
                azimuth: 90.0,
                elevation: -10.0
            }
        );
        assert_eq!(
            parse_camera("front").unwrap(),
            Camera::Named("front".into())
        );
        assert!(parse_camera("1,2").is_err());
        assert!(parse_camera("").is_err());
        assert_eq!(
            parse_camera(&Camera::default().to_string()).unwrap(),
            Camera::default()
        );
    }
}
