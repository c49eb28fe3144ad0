//! What the networks see of an observation: the paper's state in the 1-D
//! mode ([`features`]), with the robot's own sensing added in the joints mode
//! ([`joint_features`]).

use crate::env::{proprio_fields, ActionMode, Observation, Proprio, PROPRIO_DIM};

/// Length of [`features`].
pub const FEAT_DIM: usize = 8;

/// Length of [`joint_features`].
pub const JOINT_FEAT_DIM: usize = FEAT_DIM + PROPRIO_DIM;

/// What the networks see: the observation with φ as (sin φ, cos φ), since φ
/// wraps at ±π exactly where the robot stands up.
/// Order: x, ẋ, θ, θ̇, sin φ, cos φ, φ̇, f.
pub fn features(obs: &Observation) -> [f32; FEAT_DIM] {
    [
        obs.x as f32,
        obs.x_dot as f32,
        obs.theta as f32,
        obs.theta_dot as f32,
        obs.phi.sin() as f32,
        obs.phi.cos() as f32,
        obs.phi_dot as f32,
        obs.contact_force as f32,
    ]
}

/// Names of the [`features`], in order (the `features` array of `shellflip export`).
pub const FEATURES: [&str; FEAT_DIM] = [
    "x",
    "x_dot",
    "theta",
    "theta_dot",
    "sin_phi",
    "cos_phi",
    "phi_dot",
    "contact_force",
];

/// What the networks of the joints mode see: [`features`], then the sensing
/// `proprio` in its own order ([`Proprio::to_array`]).
pub fn joint_features(obs: &Observation, proprio: &Proprio) -> [f32; JOINT_FEAT_DIM] {
    let mut out = [0.0; JOINT_FEAT_DIM];
    out[..FEAT_DIM].copy_from_slice(&features(obs));
    for (o, v) in out[FEAT_DIM..].iter_mut().zip(proprio.to_array()) {
        *o = v as f32;
    }
    out
}

/// Names of the features of action mode `mode`, in order.
pub fn feature_names(mode: ActionMode) -> Vec<String> {
    let mut out: Vec<String> = FEATURES.iter().map(|s| s.to_string()).collect();
    if mode == ActionMode::Joints {
        out.extend(proprio_fields());
    }
    out
}
