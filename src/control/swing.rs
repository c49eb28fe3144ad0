//! The scripted swing: no learning, no model — the proof that the task needs resonance.
//!
//! Bang-bang pumping, `a = gain·sign φ̇` (debounced, [`RateSign`]), then the
//! shared kick/fold/push-up tail ([`Finisher`]).

use super::finisher::{Finisher, FinisherGains, RateSign};
use super::Controller;
use crate::env::Observation;

/// Gains of the scripted swing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingGains {
    /// Pumping amplitude (fraction of full action).
    pub gain: f64,
    /// Shortest time between two switches of the pumping sign (s).
    pub min_switch_s: f64,
    pub finisher: FinisherGains,
}

impl Default for SwingGains {
    fn default() -> Self {
        SwingGains {
            gain: 0.3,
            min_switch_s: 0.3,
            finisher: FinisherGains::default(),
        }
    }
}

/// Bang-bang roll-rate feedback plus the kick/fold/push-up tail.
#[derive(Debug, Clone)]
pub struct Swing {
    gains: SwingGains,
    finisher: Finisher,
    sign: RateSign,
}

impl Swing {
    pub fn new(gains: SwingGains) -> Swing {
        Swing {
            gains,
            finisher: Finisher::new(gains.finisher),
            sign: RateSign::new(gains.min_switch_s),
        }
    }
}

impl Controller for Swing {
    fn name(&self) -> &'static str {
        "swing"
    }

    fn reset(&mut self) {
        self.finisher.reset();
        self.sign.reset();
    }

    fn act(&mut self, obs: &Observation, dt: f64) -> f64 {
        let sign = self.sign.update(obs.phi_dot, dt);
        self.finisher.act(obs, dt).unwrap_or(self.gains.gain * sign)
    }
}
