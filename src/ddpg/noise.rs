//! Exploration noise: Ornstein–Uhlenbeck, faded out near upright.

use super::hyper::Hyper;
use crate::env::JOINTS;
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

    /// Processes it runs (one per action; see [`processes`]).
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

/// Processes of the exploration noise of a run of `actions` actions: one per
/// action, and in the joints mode a ninth, common to the four hips
/// ([`Hyper::hip_noise_shared`]).
pub fn processes(actions: usize) -> usize {
    if actions == JOINTS {
        JOINTS + 1
    } else {
        actions
    }
}

/// The joints mode's shaping of the noise across the motors.
impl Hyper {
    /// The joints mode's noise of each motor from the nine processes' values
    /// `raw` (one per motor, then the hips' common one): a hip's is
    /// √(1 − s)·its own + √s·the common one (s = `hip_noise_shared`: the
    /// same variance, shared), a knee's its own × `knee_noise_scale`.
    pub fn joint_noise(&self, raw: &[f64], out: &mut [f64]) {
        let s = self.hip_noise_shared;
        let (own, common) = ((1.0 - s).sqrt(), s.sqrt());
        for (o, r) in out[..4].iter_mut().zip(raw) {
            *o = own * r + common * raw[JOINTS];
        }
        for (o, r) in out[4..JOINTS].iter_mut().zip(&raw[4..]) {
            *o = self.knee_noise_scale * r;
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_noise_shares_the_hips_and_scales_the_knees() {
        let raw = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let mut out = [0.0; JOINTS];
        Hyper::default().joint_noise(&raw, &mut out);
        assert_eq!(out, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        let shaped = Hyper {
            hip_noise_shared: 1.0,
            knee_noise_scale: 0.5,
            ..Hyper::default()
        };
        shaped.joint_noise(&raw, &mut out);
        assert_eq!(out, [9.0, 9.0, 9.0, 9.0, 2.5, 3.0, 3.5, 4.0]);
        assert_eq!(processes(1), 1);
        assert_eq!(processes(JOINTS), JOINTS + 1);
    }
}
