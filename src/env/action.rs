//! The action modes: the paper's one number for all four hips
//! ([`ActionMode::Swing`]) or one servo target for each of the eight motors
//! ([`ActionMode::Joints`]), and how a joint-space action becomes servo targets.

use crate::robot::Robot;
use serde::{Deserialize, Serialize};

/// Motors of the joints mode, in action order: hips fl, fr, hl, hr, then knees fl, fr, hl, hr.
pub const JOINTS: usize = 8;

/// The motors' names, in action order (as the model names their joints).
pub const JOINT_NAMES: [&str; JOINTS] = [
    "hip_fl", "hip_fr", "hip_hl", "hip_hr", "knee_fl", "knee_fr", "knee_hl", "knee_hr",
];

/// What an action commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// The paper's 1-D mode: a ∈ [−1, 1], every hip's target at a·`hip_target_max`, knees straight.
    #[default]
    Swing,
    /// Eight servo targets in [−1, 1], each mapped onto its motor's range
    /// ([`joint_target`]); the observation adds the robot's own sensing (`Proprio`).
    Joints,
}

impl ActionMode {
    /// Every mode, the default first.
    pub const ALL: [ActionMode; 2] = [ActionMode::Swing, ActionMode::Joints];

    /// The mode's name, as `--action`, config.json and the logs spell it.
    pub fn name(self) -> &'static str {
        match self {
            ActionMode::Swing => "swing",
            ActionMode::Joints => "joints",
        }
    }

    /// The mode called `name`, if there is one.
    pub fn from_name(name: &str) -> Option<ActionMode> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Numbers in one action.
    pub fn dim(self) -> usize {
        match self {
            ActionMode::Swing => 1,
            ActionMode::Joints => JOINTS,
        }
    }

    /// The paper's mode (config.json leaves the default out).
    pub fn is_swing(&self) -> bool {
        *self == ActionMode::Swing
    }
}

impl std::fmt::Display for ActionMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The servo target (rad) of action `a` ∈ [−1, 1] for a motor whose target
/// range is `[lo, hi]` (`Robot::joint_targets`): 0 is the joint at 0 (the
/// legs straight), +1 reaches `hi`, −1 reaches `lo`, linearly in between on
/// either side. The hips' range is symmetric, so a hip's target is exactly
/// the 1-D mode's a·`hip_target_max`.
pub fn joint_target(a: f64, [lo, hi]: [f64; 2]) -> f64 {
    if a >= 0.0 {
        a * hi
    } else {
        a * -lo
    }
}

/// The joints-mode action that commands what the 1-D action `a` does: every
/// hip at `a`, every knee at 0 (straight).
pub fn swing_in_joints(a: f64) -> [f64; JOINTS] {
    [a, a, a, a, 0.0, 0.0, 0.0, 0.0]
}

/// Writes the servo targets of the joints-mode action `a` into `ctrl`.
pub(super) fn actuate_joints(ctrl: &mut [f64], robot: &Robot, a: &[f64; JOINTS]) {
    for (k, &act) in robot.hip_act.iter().chain(&robot.knee_act).enumerate() {
        ctrl[act] = joint_target(a[k], robot.joint_targets[k]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_the_default_is_the_papers() {
        for m in ActionMode::ALL {
            assert_eq!(ActionMode::from_name(m.name()), Some(m));
        }
        assert_eq!(ActionMode::default(), ActionMode::Swing);
        assert_eq!(ActionMode::from_name("torque"), None);
    }

    #[test]
    fn the_mapping_reaches_both_ends_and_keeps_zero() {
        let r = [-0.2, 2.6];
        assert_eq!(joint_target(1.0, r), 2.6);
        assert_eq!(joint_target(-1.0, r), -0.2);
        assert_eq!(joint_target(0.0, r), 0.0);
        assert_eq!(joint_target(0.5, r), 1.3);
        let a: f64 = -0.3;
        assert_eq!(joint_target(a, [-1.45, 1.45]), a * 1.45);
    }
}
