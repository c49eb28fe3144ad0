//! Exploration noise: Ornstein–Uhlenbeck, faded out near upright.

use super::hyper::Hyper;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// Ornstein–Uhlenbeck noise, discretized at the control period: a random walk
/// pulled back to 0 with correlation time `tau_s`, stationary std `std`.
/// Temporally correlated noise moves the position-servoed legs; white noise at
/// 50 Hz would be averaged away by the servo.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OuNoise {
    state: f64,
}

impl OuNoise {
    /// The next value: exact discretization of the OU process over `dt`.
    pub fn sample(&mut self, rng: &mut Rng, std: f64, tau_s: f64, dt: f64) -> f64 {
        let decay = (-dt / tau_s).exp();
        self.state = decay * self.state + std * (1.0 - decay * decay).sqrt() * rng.normal();
        self.state
    }

    pub fn reset(&mut self) {
        self.state = 0.0;
    }
}

/// The fade of the exploration noise near upright (`Hyper::noise_fade_from`, …).
impl Hyper {
    /// The exploration noise's standard deviation at roll `phi`: `std` up to
    /// `noise_fade_from`, falling linearly to `noise_upright_std` at `noise_fade_to`.
    pub fn noise_scale(&self, std: f64, phi: f64) -> f64 {
        let w = ((crate::env::wrap_pi(phi).abs() - self.noise_fade_from)
            / (self.noise_fade_to - self.noise_fade_from))
            .clamp(0.0, 1.0);
        std + (self.noise_upright_std.min(std) - std) * w
    }
}
