//! Energy pumping (Åström–Furuta): a model-based swing-up on the rocking energy.
//!
//! The robot as a rigid rolling shell ([`crate::robot::Rolling`]) has rocking
//! energy `E = ½ I_A φ̇² + M g d (1 − cos φ)`. The legs swing in phase with the
//! roll rate with an effort proportional to the energy still missing,
//! `a = sat(k (E* − E)) · sign φ̇`, where `E*` is the energy of a rocking
//! amplitude past the kick threshold. This is the strong classical reference
//! the paper lacks; the shared tail stands the robot up.

use super::finisher::{Finisher, FinisherGains, RateSign};
use super::tuning::Tuning;
use super::Controller;
use crate::env::Observation;
use crate::robot::Rolling;

/// Gains of the energy controller.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EnergyGains {
    /// Target: the energy of a rest at this roll angle (rad).
    pub target_angle: f64,
    /// Effort per joule of missing energy.
    pub k: f64,
    /// Largest swing effort (fraction of full action).
    pub max_effort: f64,
    /// Debounce of the roll-rate sign (s).
    pub min_switch_s: f64,
    #[serde(skip)]
    pub finisher: FinisherGains,
}

impl EnergyGains {
    /// The gains for the robot measured as `t` (robot.xml's, scaled: [`Tuning`]):
    /// the target 1.4 rad just past the edge, 0.2 of effort per joule missing.
    pub fn tuned(t: &Tuning) -> EnergyGains {
        EnergyGains {
            target_angle: t.angle(1.4),
            k: t.per_joule(0.2),
            max_effort: 0.6,
            min_switch_s: t.time(0.3),
            finisher: FinisherGains::tuned(t),
        }
    }
}

/// The energy-pumping controller.
#[derive(Debug, Clone)]
pub struct Energy {
    gains: EnergyGains,
    rolling: Rolling,
    target: f64,
    finisher: Finisher,
    sign: RateSign,
}

impl Energy {
    /// A controller for the robot whose rolling parameters are `rolling`.
    pub fn new(gains: EnergyGains, rolling: Rolling) -> Energy {
        Energy {
            gains,
            rolling,
            target: rolling.energy(gains.target_angle, 0.0),
            finisher: Finisher::new(gains.finisher),
            sign: RateSign::new(gains.min_switch_s),
        }
    }
}

impl Controller for Energy {
    fn name(&self) -> &'static str {
        "energy"
    }

    fn reset(&mut self) {
        self.finisher.reset();
        self.sign.reset();
    }

    fn act(&mut self, obs: &Observation, dt: f64) -> f64 {
        let sign = self.sign.update(obs.phi_dot, dt);
        if let Some(a) = self.finisher.act(obs, dt) {
            return a;
        }
        let missing = self.target - self.rolling.energy(obs.phi, obs.phi_dot);
        (self.gains.k * missing).clamp(0.0, self.gains.max_effort) * sign
    }
}
