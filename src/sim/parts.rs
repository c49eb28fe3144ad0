//! What the robot contract checks of a [`Model`] beyond names and sizes:
//! which body a joint moves and about which axis, which joint an actuator
//! drives, and what a sensor measures (`robot::contract`).

use super::ffi;
use super::model::{Model, ObjType};

/// What a sensor measures, as far as the robot contract asks (`sensor_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    /// Angular velocity in the site's frame (3 values).
    Gyro,
    /// Normal contact force summed inside the site's volume (1 value).
    Touch,
    /// Any other sensor type.
    Other,
}

impl Model {
    /// Id of the body joint `joint` moves.
    pub fn jnt_body(&self, joint: usize) -> usize {
        self.array(self.raw().jnt_bodyid, self.count(ObjType::Joint))[joint] as usize
    }
    /// Axis of joint `joint` in its body's frame (a hinge's rotation axis).
    pub fn jnt_axis(&self, joint: usize) -> [f64; 3] {
        let a = &self.array(self.raw().jnt_axis, 3 * self.count(ObjType::Joint))[3 * joint..];
        [a[0], a[1], a[2]]
    }

    /// The joint actuator `act` drives, if its transmission is a joint.
    pub fn actuator_joint(&self, act: usize) -> Option<usize> {
        let n = self.nu();
        let trn = self.array(self.raw().actuator_trntype, n)[act] as i64;
        let id = self.array(self.raw().actuator_trnid, 2 * n)[2 * act];
        (trn == ffi::mjtTrn__mjTRN_JOINT as i64 && id >= 0).then_some(id as usize)
    }

    /// What sensor `sensor` measures.
    pub fn sensor_kind(&self, sensor: usize) -> SensorKind {
        let t = self.array(self.raw().sensor_type, self.count(ObjType::Sensor))[sensor] as i64;
        if t == ffi::mjtSensor__mjSENS_GYRO as i64 {
            SensorKind::Gyro
        } else if t == ffi::mjtSensor__mjSENS_TOUCH as i64 {
            SensorKind::Touch
        } else {
            SensorKind::Other
        }
    }
}
