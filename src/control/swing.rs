//! The scripted swing: no learning, no model — the proof that the task needs resonance.
//!
//! Bang-bang pumping, `a = gain·sign φ̇` (debounced, [`RateSign`]), then the
//! shared kick/fold/push-up tail ([`Finisher`]). With full effort, an early
//! kick and a quick push-up ([`SwingGains::bangbang`]) the same law is
//! `bangbang`, the strongest simple classical controller we found.

use super::finisher::{Finisher, FinisherGains, RateSign, UPRIGHT_AT};
use super::tuning::Tuning;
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

impl SwingGains {
    /// The scripted swing for the robot measured as `t`: 0.3 of full effort,
    /// debounced by 0.3 s on robot.xml (scaled: [`Tuning`]), the shared tail.
    pub fn tuned(t: &Tuning) -> SwingGains {
        SwingGains {
            gain: 0.3,
            min_switch_s: t.time(0.3),
            finisher: FinisherGains::tuned(t),
        }
    }

    /// `bangbang`: full effort in phase with the roll rate, the kick at 0.3 rad,
    /// a 0.1 s fold and a push-up at 1.0 per second on robot.xml (scaled) —
    /// the best point of the sweep of `shellflip tune` (`docs/controllers.md`).
    pub fn bangbang(t: &Tuning) -> SwingGains {
        SwingGains {
            gain: 1.0,
            min_switch_s: t.time(0.3),
            finisher: FinisherGains {
                kick_at: t.angle(0.3),
                upright_at: UPRIGHT_AT,
                fold_hold_s: t.time(0.1),
                push_rate: t.rate(1.0),
            },
        }
    }
}

/// Bang-bang roll-rate feedback plus the kick/fold/push-up tail.
#[derive(Debug, Clone)]
pub struct Swing {
    name: &'static str,
    gains: SwingGains,
    finisher: Finisher,
    sign: RateSign,
}

impl Swing {
    /// The scripted swing (`swing`) with `gains`.
    pub fn new(gains: SwingGains) -> Swing {
        Swing::named("swing", gains)
    }

    /// The same law under another controller name (`bangbang`).
    pub fn named(name: &'static str, gains: SwingGains) -> Swing {
        Swing {
            name,
            gains,
            finisher: Finisher::new(gains.finisher),
            sign: RateSign::new(gains.min_switch_s),
        }
    }
}

impl Controller for Swing {
    fn name(&self) -> &'static str {
        self.name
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
