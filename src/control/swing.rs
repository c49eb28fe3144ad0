//! The scripted swing: no learning, no model — the proof that the task needs resonance.
//!
//! Phases: **pump** (legs swung with the roll rate's sign, `a = gain·sign φ̇`,
//! at least `min_switch_s` between switches since the sign chatters near the
//! turning points), then a **kick** once |φ| passes `kick_at` while still
//! rising (legs thrown to the opposite side, lifting the downhill legs clear of
//! the ground), held as a **fold** until the body is near upright, then a slow
//! **push-up** back to straight legs. Every classical controller reuses the
//! kick/fold/push-up tail ([`Finisher`]) after its own pumping law.

use super::Controller;
use crate::env::Observation;

/// The tail of every swing-up: kick at the edge, fold, push up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinisherGains {
    /// |φ| (rad) past which, while still rising, the legs are kicked.
    pub kick_at: f64,
    /// |φ| (rad) past which the body counts as over the edge: fold, then push up.
    pub upright_at: f64,
    /// How long the fold is held once over the edge (s).
    pub fold_hold_s: f64,
    /// Push-up speed: fraction of the fold undone per second.
    pub push_rate: f64,
}

impl Default for FinisherGains {
    fn default() -> Self {
        FinisherGains {
            kick_at: 1.0,
            upright_at: 2.6,
            fold_hold_s: 0.5,
            push_rate: 0.5,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// The pumping law of the controller decides.
    Pump,
    /// Legs thrown to `-dir` while the roll (sign `dir`) carries over the edge.
    Kick { dir: f64 },
    /// Over the edge since `t`: hold the fold, then push up.
    Fold { dir: f64, since: f64 },
}

/// State machine of the kick/fold/push-up tail, driven by any pumping law.
#[derive(Debug, Clone)]
pub struct Finisher {
    pub gains: FinisherGains,
    phase: Phase,
    t: f64,
}

impl Finisher {
    pub fn new(gains: FinisherGains) -> Finisher {
        Finisher {
            gains,
            phase: Phase::Pump,
            t: 0.0,
        }
    }

    pub fn reset(&mut self) {
        self.phase = Phase::Pump;
        self.t = 0.0;
    }

    /// True while the pumping law is in charge.
    pub fn pumping(&self) -> bool {
        self.phase == Phase::Pump
    }

    /// The action of the tail, or `None` while pumping (then the caller's law acts).
    pub fn act(&mut self, obs: &Observation, dt: f64) -> Option<f64> {
        let g = self.gains;
        self.t += dt;
        let (phi, rate) = (obs.phi, obs.phi_dot);
        if let Phase::Pump = self.phase {
            if phi.abs() > g.kick_at && phi * rate > 0.0 {
                self.phase = Phase::Kick { dir: phi.signum() };
            }
        }
        if let Phase::Kick { dir } = self.phase {
            if phi.abs() > g.upright_at {
                self.phase = Phase::Fold { dir, since: self.t };
            } else if rate * dir < 0.0 && phi.abs() < g.kick_at {
                // Fell back short of the edge: pump again.
                self.phase = Phase::Pump;
                return None;
            }
        }
        match self.phase {
            Phase::Pump => None,
            Phase::Kick { dir } => Some(-dir),
            Phase::Fold { dir, since } => {
                let el = self.t - since;
                let k = if el < g.fold_hold_s {
                    1.0
                } else {
                    (1.0 - (el - g.fold_hold_s) * g.push_rate).max(0.0)
                };
                Some(-dir * k)
            }
        }
    }
}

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
    sign: f64,
    since_switch: f64,
}

impl Swing {
    pub fn new(gains: SwingGains) -> Swing {
        Swing {
            gains,
            finisher: Finisher::new(gains.finisher),
            sign: 0.0,
            since_switch: f64::INFINITY,
        }
    }
}

impl Controller for Swing {
    fn name(&self) -> &'static str {
        "swing"
    }

    fn reset(&mut self) {
        self.finisher.reset();
        self.sign = 0.0;
        self.since_switch = f64::INFINITY;
    }

    fn act(&mut self, obs: &Observation, dt: f64) -> f64 {
        self.since_switch += dt;
        if let Some(a) = self.finisher.act(obs, dt) {
            return a;
        }
        let want = if obs.phi_dot > 0.0 { 1.0 } else { -1.0 };
        if want != self.sign && self.since_switch >= self.gains.min_switch_s {
            self.sign = want;
            self.since_switch = 0.0;
        }
        self.gains.gain * self.sign
    }
}
