//! Helpers shared by the integration tests.

use shellflip::robot::Robot;
use shellflip::sim::Model;
use std::process::Command;

/// The project's robot model.
pub const MJCF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml");

/// Loads the robot model and resolves its parts.
pub fn load() -> (Model, Robot) {
    let model = Model::from_xml_file(MJCF).expect("robot.xml loads");
    let robot = Robot::new(&model).expect("robot parts resolve");
    (model, robot)
}

/// Runs the `shellflip` binary; returns (exit code, stdout, stderr).
pub fn shellflip(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_shellflip"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
