//! `shellflip render`: videos drawn by MuJoCo's renderer offscreen (OSMesa)
//! and encoded by Debian's ffmpeg, read back with ffprobe and ffmpeg — their
//! size, their frame count, what is on them — and every refusal.

mod common;

use common::MJCF;
use shellflip::sim::Model;
use shellflip::video::{self, Camera, Clip, Settings};
use std::ffi::OsStr;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh directory under the system's temporary one.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shellflip-render-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs the binary with `args` (strings or paths); (exit code, stdout, stderr).
fn run(args: &[&dyn AsRef<OsStr>]) -> (i32, String, String) {
    let args: Vec<&OsStr> = args.iter().map(|a| a.as_ref()).collect();
    common::shellflip(&args)
}

/// An eval log of one episode of `controller` (seed 0), with its poses.
fn log_of(dir: &Path, controller: &str) -> PathBuf {
    let path = dir.join(format!("{controller}.mcap"));
    let (code, _, err) = run(&[
        &"eval",
        &MJCF,
        &"--controller",
        &controller,
        &"--episodes",
        &"1",
        &"--threads",
        &"1",
        &"--log",
        &path,
    ]);
    assert_eq!(code, 0, "{err}");
    path
}

/// Width, height and frame count of the video at `path`, as ffprobe reads it.
fn probe(path: &Path) -> (usize, usize, usize) {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=width,height,nb_read_frames",
            "-of",
            "csv=p=0",
        ])
        .arg(path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let v: Vec<usize> = text.trim().split(',').map(|s| s.parse().unwrap()).collect();
    (v[0], v[1], v[2])
}

/// Every frame of the video at `path`, decoded to RGB (`w × h × 3` bytes each).
fn frames(path: &Path, w: usize, h: usize) -> Vec<Vec<u8>> {
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
        .chunks_exact(w * h * 3)
        .map(<[u8]>::to_vec)
        .collect()
}

/// Share of the pixels in `rgb` that have the shell's colour (its MJCF
/// rgba, 0.85 0.45 0.2: orange, under any light): red well above green
/// well above blue.
fn shell_share(rgb: &[u8]) -> f64 {
    let (model, robot) = common::load();
    let c = model.geom(robot.shell_geom).rgba;
    assert!(
        c[0] > c[1] && c[1] > c[2],
        "the test's colour rule assumes an orange shell: {c:?}"
    );
    let px = rgb.len() / 3;
    let orange = rgb
        .chunks_exact(3)
        .filter(|p| {
            let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
            r > g + 20 && g > b + 10 && r > 60
        })
        .count();
    orange as f64 / px as f64
}

/// Mean absolute difference of two images (0–255).
fn diff(a: &[u8], b: &[u8]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x as i32 - *y as i32).abs() as f64)
        .sum::<f64>()
        / a.len() as f64
}

/// Files in `dir`, by name.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_logged_episode_is_drawn_at_the_asked_size_one_frame_per_step_and_rolling() {
    let dir = scratch("log");
    let log = log_of(&dir, "pid");
    let out = dir.join("pid.mp4");
    let (code, stdout, err) = run(&[
        &"render",
        &log,
        &"--out",
        &out,
        &"--width",
        &"160",
        &"--height",
        &"120",
        &"--fps",
        &"10",
        &"--shadows",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.starts_with("wrote "), "{stdout}");
    let run = shellflip::log::read_run(&log).unwrap();
    let t = &run.traces[0].samples;
    let duration = t.last().unwrap().t - t[0].t;
    let (w, h, n) = probe(&out);
    assert_eq!((w, h), (160, 120));
    let expected = duration * 10.0;
    assert!(
        (n as f64 - expected).abs() <= 1.0,
        "{n} frames for {duration} s at 10 fps"
    );
    let all = frames(&out, w, h);
    assert_eq!(all.len(), n);
    // The shell is on screen in every frame, and it moves as it rolls:
    // during the swing-up (the first 8 s) every frame differs from the last.
    for (i, f) in all.iter().enumerate() {
        assert!(
            shell_share(f) > 0.02,
            "frame {i}: {:.3} of it shell-coloured",
            shell_share(f)
        );
    }
    for i in 1..80 {
        assert!(
            diff(&all[i - 1], &all[i]) > 0.05,
            "frames {} and {i} are alike",
            i - 1
        );
    }
    assert_eq!(
        names(&dir),
        ["pid.mcap", "pid.mp4"],
        "no temporary file left"
    );
}

#[test]
fn two_logs_side_by_side_the_shorter_holding_its_last_frame() {
    let dir = scratch("side");
    let pid = log_of(&dir, "pid");
    let fast = log_of(&dir, "bangbang");
    let out = dir.join("both.gif");
    let (code, _, err) = run(&[
        &"render",
        &pid,
        &fast,
        &"--out",
        &out,
        &"--width",
        &"96",
        &"--height",
        &"72",
        &"--fps",
        &"5",
    ]);
    assert_eq!(code, 0, "{err}");
    let span = |p: &Path| {
        let s = &shellflip::log::read_run(p).unwrap().traces[0].samples;
        s.last().unwrap().t - s[0].t
    };
    let (long, short) = (span(&pid), span(&fast));
    assert!(
        short + 2.0 < long,
        "bangbang ({short} s) recovers well before pid ({long} s)"
    );
    let (w, h, n) = probe(&out);
    assert_eq!((w, h), (192, 72), "two panels of 96 × 72");
    assert!(
        (n as f64 - long * 5.0).abs() <= 1.0,
        "{n} frames: the longer episode's"
    );
    let all = frames(&out, w, h);
    let half = |f: &[u8], right: bool| -> Vec<u8> {
        f.chunks_exact(w * 3)
            .flat_map(|row| {
                if right {
                    &row[96 * 3..]
                } else {
                    &row[..96 * 3]
                }
                .to_vec()
            })
            .collect()
    };
    // After the short episode's end, its panel no longer changes (the GIF's
    // palette dither aside) while the long one's still does.
    let end = (short * 5.0).ceil() as usize + 1;
    let last = &all[n - 1];
    for f in &all[end..n - 1] {
        assert!(
            diff(&half(f, true), &half(last, true)) < 1.0,
            "the held panel changed"
        );
    }
    let moving =
        (end..n - 1).filter(|&i| diff(&half(&all[i], false), &half(&all[i + 1], false)) > 0.05);
    assert!(
        moving.count() > (n - 1 - end) / 2,
        "the long episode's panel keeps moving"
    );
    for f in [&all[0], last] {
        assert!(shell_share(&half(f, false)) > 0.02 && shell_share(&half(f, true)) > 0.02);
    }
}

#[test]
fn a_run_is_the_same_video_for_the_same_seed_and_its_own_length() {
    let dir = scratch("run");
    let (a, b) = (dir.join("a.gif"), dir.join("b.gif"));
    for out in [&a, &b] {
        let (code, _, err) = run(&[
            &"render",
            &MJCF,
            &"--controller",
            &"swing",
            &"--seed",
            &"4",
            &"--out",
            out,
            &"--width",
            &"64",
            &"--height",
            &"48",
            &"--fps",
            &"4",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        "same seed, same bytes"
    );
    // The episode the command ran is the one the library runs from the same seed.
    let (model, robot) = common::load();
    let cfg = shellflip::env::EnvConfig::default();
    let mut ctrl = shellflip::registry::factory("swing", None, &model, &robot).unwrap()().unwrap();
    let seed = shellflip::eval::episode_seed(4, 0);
    let clip = Clip::run("swing", &model, cfg, ctrl.as_mut(), seed).unwrap();
    let (w, h, n) = probe(&a);
    assert_eq!((w, h), (64, 48));
    assert_eq!(n, video::frame_count(clip.duration(), 4));
}

#[test]
fn an_interrupted_or_failed_video_leaves_nothing_behind() {
    let dir = scratch("stop");
    let (model, robot) = common::load();
    let mut ctrl =
        shellflip::registry::factory("bangbang", None, &model, &robot).unwrap()().unwrap();
    let clip = Clip::run("bangbang", &model, Default::default(), ctrl.as_mut(), 7).unwrap();
    let settings = Settings {
        width: 64,
        height: 48,
        fps: 10,
        camera: Camera::default(),
        shadows: false,
    };
    let out = dir.join("stopped.mp4");
    let mut stop_at_3 = |done: usize, _: usize| {
        if done == 3 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let err =
        video::write(std::slice::from_ref(&clip), &settings, &out, &mut stop_at_3).unwrap_err();
    assert!(err.to_string().contains("interrupted"), "{err}");
    assert!(names(&dir).is_empty(), "left: {:?}", names(&dir));
    // A camera the model does not have: refused before any file is made.
    let named = Settings {
        camera: Camera::Named("overhead".into()),
        ..settings.clone()
    };
    let err = video::write(std::slice::from_ref(&clip), &named, &out, &mut |_, _| {
        ControlFlow::Continue(())
    })
    .unwrap_err();
    assert_eq!(err.settings(), ["camera"], "{err}");
    assert!(names(&dir).is_empty());
    // And one written to the end is complete.
    let done = video::write(&[clip], &settings, &out, &mut |_, _| {
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(probe(&out), (64, 48, done.frames));
    assert_eq!(names(&dir), ["stopped.mp4"]);
}

/// Runs `render` expecting a refusal: exit code 2, one line on stderr
/// containing `words`, nothing on stdout, and no file added to `dir`.
fn refused(dir: &Path, args: &[&dyn AsRef<OsStr>], words: &str) {
    refused_with(dir, args, words, &[])
}

fn refused_with(dir: &Path, args: &[&dyn AsRef<OsStr>], words: &str, env: &[(&str, &OsStr)]) {
    let before = names(dir);
    let shown: Vec<String> = args
        .iter()
        .map(|a| a.as_ref().to_string_lossy().into_owned())
        .collect();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_shellflip"));
    cmd.arg("render").args(args.iter().map(|a| a.as_ref()));
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{shown:?}: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.contains(words),
        "{shown:?}: '{err}' should say '{words}'"
    );
    assert!(out.stdout.is_empty());
    assert_eq!(names(dir), before, "{shown:?} left a file");
}

#[test]
fn every_bad_input_is_refused_on_one_line() {
    let dir = scratch("bad");
    let log = log_of(&dir, "pid");
    let out = dir.join("v.mp4");
    let small: [&dyn AsRef<OsStr>; 4] = [&"--width", &"32", &"--height", &"24"];
    refused(
        &dir,
        &[&log, &"--out", &out, &"--episode", &"1"],
        "--episode 1 is out of range",
    );
    refused(&dir, &[&log, &"--out", &"/dev/null"], "is a device");
    refused(&dir, &[&log, &"--out", &"/dev/full"], "is a device");
    refused(&dir, &[&log, &"--out", &log], "an input of this command");
    refused(
        &dir,
        &[&log, &"--out", &dir.join("v.avi")],
        "unknown video extension '.avi'",
    );
    // Each setting out of range: (its flag, a bad value, the output, what the error says).
    let gif = dir.join("v.gif");
    for (flag, value, to, words) in [
        ("--width", "0", &out, "--width must be from"),
        ("--height", "100000", &out, "--height must be from"),
        ("--width", "321", &out, "--width must be even"),
        ("--fps", "0", &out, "--fps must be from 1"),
        ("--fps", "60", &gif, "--fps must be from 1 to 50"),
        ("--camera", "0,0,-30", &out, "--camera's distance"),
        ("--camera", "top", &out, "no camera of that name"),
    ] {
        refused(&dir, &[&log, &"--out", to, &flag, &value], words);
    }
    refused(&dir, &[&MJCF, &"--out", &out], "is an MJCF file");
    refused(
        &dir,
        &[&MJCF, &log, &"--controller", &"pid", &"--out", &out],
        "one MJCF file",
    );
    refused(
        &dir,
        &[&log, &"--seed", &"3", &"--out", &out],
        "for a run with --controller",
    );
    refused(
        &dir,
        &[
            &MJCF,
            &"--out",
            &out,
            &"--controller",
            &"lqr",
            &"--policy",
            &dir,
        ],
        "--policy is only for --controller ddpg",
    );
    refused(
        &dir,
        &[&MJCF, &"--out", &out, &"--controller", &"ddpg"],
        "needs --policy",
    );
    let not_log = dir.join("notes.mcap");
    std::fs::write(&not_log, b"not a log").unwrap();
    refused(&dir, &[&not_log, &"--out", &out], "not an MCAP file");

    // A log without body poses: its episodes written by the library without them.
    let (model, robot) = common::load();
    let mut env = shellflip::env::Env::new(&model, &robot, Default::default()).unwrap();
    let mut ctrl = shellflip::registry::factory("pid", None, &model, &robot).unwrap()().unwrap();
    let trace = shellflip::rollout::run_episode(&mut env, ctrl.as_mut(), 0, 1).unwrap();
    let row = shellflip::metrics::table2("pid", std::slice::from_ref(&trace), None);
    let info = shellflip::log::RunInfo {
        controller: "pid".into(),
        seed: 1,
        mjcf_text: std::fs::read_to_string(MJCF).unwrap(),
        parameters: serde_json::json!({}),
    };
    let bare = dir.join("bare.mcap");
    shellflip::log::write_eval(&bare, &info, &model, &[trace], &row).unwrap();
    refused(&dir, &[&bare, &"--out", &out], "has no body poses");

    // A model whose bodies are not the log's.
    let other = dir.join("other.xml");
    std::fs::write(&other, r#"<mujoco><worldbody><body name="b"><freejoint/><geom size="0.1"/></body></worldbody></mujoco>"#).unwrap();
    refused(
        &dir,
        &[&log, &"--model", &other, &"--out", &out],
        "not the model's",
    );

    // ffmpeg missing from PATH, and ffmpeg failing (its last words reported).
    let empty = scratch("nopath");
    let args: [&dyn AsRef<OsStr>; 7] =
        [&log, &"--out", &out, small[0], small[1], small[2], small[3]];
    refused_with(
        &dir,
        &args,
        "ffmpeg is not installed",
        &[("PATH", empty.as_os_str())],
    );
    let fake = empty.join("ffmpeg");
    std::fs::write(
        &fake,
        "#!/bin/sh\necho 'starting' >&2\necho 'Unknown encoder libx264 (fake)' >&2\nexit 1\n",
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    refused_with(
        &dir,
        &args,
        "ffmpeg failed (exit status: 1): Unknown encoder libx264 (fake)",
        &[("PATH", empty.as_os_str())],
    );

    // No usable OpenGL: Mesa told to offer a version MuJoCo cannot draw with.
    refused_with(
        &dir,
        &args,
        "no OpenGL context",
        &[("MESA_GL_VERSION_OVERRIDE", OsStr::new("1.0"))],
    );
    assert!(Model::from_xml_file(MJCF).is_ok());
}

#[test]
fn a_terrain_log_replays_as_its_run_draws_it_ground_included() {
    let dir = scratch("terrain");
    let log = dir.join("terrain.mcap");
    let (code, _, err) = run(&[
        &"eval",
        &MJCF,
        &"--controller",
        &"pid",
        &"--task",
        &"terrain",
        &"--seed",
        &"2",
        &"--episodes",
        &"1",
        &"--threads",
        &"1",
        &"--log",
        &log,
    ]);
    assert_eq!(code, 0, "{err}");
    let (replay, direct) = (dir.join("replay.mp4"), dir.join("run.mp4"));
    let attached = dir.join("attached.mp4");
    let size: [&dyn AsRef<OsStr>; 4] = [&"--width", &"96", &"--height", &"72"];
    let (code, _, err) = run(&[
        &"render", &log, &"--model", &MJCF, &"--out", &replay, size[0], size[1], size[2], size[3],
    ]);
    assert_eq!(code, 0, "{err}");
    // Without `--model` the ground is drawn on the MJCF the log carries: the same frames.
    let (code, _, err) = run(&[
        &"render", &log, &"--out", &attached, size[0], size[1], size[2], size[3],
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(frames(&attached, 96, 72) == frames(&replay, 96, 72));
    // The same episode run directly: `render --seed S` is `eval --seed S`'s first.
    let (code, _, err) = run(&[
        &"render",
        &MJCF,
        &"--controller",
        &"pid",
        &"--task",
        &"terrain",
        &"--seed",
        &"2",
        &"--out",
        &direct,
        size[0],
        size[1],
        size[2],
        size[3],
    ]);
    assert_eq!(code, 0, "{err}");
    let (a, b) = (frames(&replay, 96, 72), frames(&direct, 96, 72));
    assert_eq!(a.len(), b.len());
    // The log's poses are single precision: the frames agree to within one
    // level of 255 on average (a few edge pixels move), ground and robot alike.
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| diff(x, y))
        .fold(0.0, f64::max);
    assert!(worst < 1.0, "frames differ by up to {worst}");
    // And the ground is not the flat floor: a frame of the nominal task differs.
    let flat = dir.join("flat.mp4");
    let (code, _, err) = run(&[
        &"render",
        &MJCF,
        &"--controller",
        &"pid",
        &"--seed",
        &"2",
        &"--out",
        &flat,
        size[0],
        size[1],
        size[2],
        size[3],
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        diff(&frames(&flat, 96, 72)[0], &a[0]) > 2.0,
        "the terrain is drawn"
    );
}

#[test]
fn a_named_camera_of_the_model_films_from_where_the_mjcf_puts_it() {
    let dir = scratch("camera");
    let log = log_of(&dir, "bangbang");
    let xml = std::fs::read_to_string(MJCF).unwrap();
    let with = |camera: &str| xml.replacen("<worldbody>", &format!("<worldbody>{camera}"), 1);
    let fixed = dir.join("fixed.xml");
    std::fs::write(
        &fixed,
        with(r#"<camera name="side" pos="0 -5 1" xyaxes="1 0 0 0 0.2 1"/>"#),
    )
    .unwrap();
    let moving = dir.join("moving.xml");
    std::fs::write(
        &moving,
        with(r#"<camera name="chase" mode="trackcom" pos="0 -5 1"/>"#),
    )
    .unwrap();
    let (side, track) = (dir.join("side.gif"), dir.join("track.gif"));
    let size: [&dyn AsRef<OsStr>; 6] = [&"--width", &"96", &"--height", &"72", &"--fps", &"2"];
    let (code, _, err) = run(&[
        &"render",
        &log,
        &"--model",
        &fixed,
        &"--camera",
        &"side",
        &"--out",
        &side,
        size[0],
        size[1],
        size[2],
        size[3],
        size[4],
        size[5],
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&[
        &"render", &log, &"--out", &track, size[0], size[1], size[2], size[3], size[4], size[5],
    ]);
    assert_eq!(code, 0, "{err}");
    let (a, b) = (frames(&side, 96, 72), frames(&track, 96, 72));
    assert_eq!(a.len(), b.len());
    // From 5 m to the side the shell is smaller than from 3 m behind it, and the view differs.
    assert!(shell_share(&a[0]) > 0.002, "the shell is in the side view");
    assert!(
        shell_share(&a[0]) < shell_share(&b[0]),
        "{} {}",
        shell_share(&a[0]),
        shell_share(&b[0])
    );
    assert!(diff(&a[0], &b[0]) > 2.0);
    refused(
        &dir,
        &[
            &log,
            &"--model",
            &moving,
            &"--camera",
            &"chase",
            &"--out",
            &dir.join("x.gif"),
        ],
        "only a camera fixed to its body",
    );
}

#[test]
fn the_renderer_refuses_a_state_of_another_model_and_a_camera_it_lacks() {
    let (model, _) = common::load();
    let other = Model::from_xml_str(
        r#"<mujoco><worldbody><body><freejoint/><geom size="0.1"/></body></worldbody></mujoco>"#,
    )
    .unwrap();
    let mut r = shellflip::sim::Renderer::new(&model, 32, 24, false).unwrap();
    let orbit = shellflip::sim::View::Orbit {
        lookat: [0.0; 3],
        distance: 3.0,
        azimuth: 0.0,
        elevation: -30.0,
    };
    let mut foreign = shellflip::sim::Data::new(&other).unwrap();
    let err = r.render(&mut foreign, &orbit, ("", "")).unwrap_err();
    assert!(err.to_string().contains("another model"), "{err}");
    let mut own = shellflip::sim::Data::new(&model).unwrap();
    own.forward().unwrap();
    let err = r
        .render(&mut own, &shellflip::sim::View::Fixed(0), ("", ""))
        .unwrap_err();
    assert!(err.to_string().contains("camera 0 out of range"), "{err}");
    let image = r.render(&mut own, &orbit, ("a", "b")).unwrap();
    assert_eq!(image.len(), 32 * 24 * 3);
    assert!(
        shell_share(image) > 0.02,
        "the robot at its model pose is drawn"
    );
}
