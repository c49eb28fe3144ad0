//! Exploration noise: Ornstein–Uhlenbeck, faded out near upright.

use super::hyper::Hyper;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// Ornstein–Uhlenbeck noise, discretized at the control period: a random walk
/// pulled back to 0 with correlation time `tau_s`, stationary std `std`.
/// Temporally correlated noise moves the position-servoed legs; white noise at
/// 50 Hz would be averaged away by the servo. One independent process per
/// action (the first's state is `state`, as checkpoints of the 1-D mode
/// store it; the others' are `others`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OuNoise {
    state: f64,
    /// The processes of actions 2, 3, … (none in the 1-D mode).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    others: Vec<f64>,
}

impl OuNoise {
    /// Noise for `actions` actions, every process at 0.
    pub fn new(actions: usize) -> OuNoise {
        OuNoise {
            state: 0.0,
            others: vec![0.0; actions.saturating_sub(1)],
        }
    }

    /// Actions it makes noise for.
    pub fn actions(&self) -> usize {
        1 + self.others.len()
    }

    /// The next value of every process, into `out` (action 0 first, each
    /// drawing one normal from `rng`): exact discretization of the OU
    /// process over `dt`, each value times `scale`.
    pub fn sample_into(
        &mut self,
        rng: &mut Rng,
        std: f64,
        tau_s: f64,
        dt: f64,
        scale: f64,
        out: &mut [f64],
    ) {
        let decay = (-dt / tau_s).exp();
        let states = std::iter::once(&mut self.state).chain(self.others.iter_mut());
        for (x, o) in states.zip(out) {
            *x = decay * *x + std * (1.0 - decay * decay).sqrt() * rng.normal();
            *o = scale * *x;
        }
    }

    pub fn reset(&mut self) {
        self.state = 0.0;
        self.others.fill(0.0);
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
