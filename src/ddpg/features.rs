//! What the networks see of an observation.

use crate::env::Observation;

/// Length of [`features`].
pub const FEAT_DIM: usize = 8;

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
