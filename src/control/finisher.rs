//! What every swing-up controller shares: the tail after the pumping (kick at
//! the edge, fold, push-up) and a debounced sign of the roll rate.
//!
//! The tail: once |φ| passes `kick_at` while still rising, the legs are thrown
//! to the side opposite to φ's sign (lifting the downhill legs clear of the
//! ground so they do not prop the body), held folded until the body is over the
//! edge and near upright, then slowly pushed back to straight legs to stand.

use super::tuning::Tuning;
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

impl FinisherGains {
    /// The tail of PID, LQR, energy and swing for the robot measured as `t`:
    /// the kick at 1.0 rad, a 0.5 s fold and a push-up at 0.5 per second on
    /// robot.xml, scaled ([`Tuning`]). Upright is near π on every robot, so
    /// `upright_at` is not scaled.
    pub fn tuned(t: &Tuning) -> FinisherGains {
        FinisherGains {
            kick_at: t.angle(1.0),
            upright_at: UPRIGHT_AT,
            fold_hold_s: t.time(0.5),
            push_rate: t.rate(0.5),
        }
    }
}

/// |φ| (rad) past which the body counts as over the edge, on every robot.
pub const UPRIGHT_AT: f64 = 2.6;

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

/// The sign of φ̇, switched at most once per `min_switch_s`: near the turning
/// points the rate's sign chatters at ≈ 3 Hz with the legs' reaction.
#[derive(Debug, Clone, PartialEq)]
pub struct RateSign {
    pub min_switch_s: f64,
    sign: f64,
    since_switch: f64,
}

impl RateSign {
    pub fn new(min_switch_s: f64) -> RateSign {
        RateSign {
            min_switch_s,
            sign: 0.0,
            since_switch: f64::INFINITY,
        }
    }

    pub fn reset(&mut self) {
        self.sign = 0.0;
        self.since_switch = f64::INFINITY;
    }

    /// The debounced sign (±1, 0 before the first call) after observing `rate`.
    pub fn update(&mut self, rate: f64, dt: f64) -> f64 {
        self.since_switch += dt;
        let want = if rate > 0.0 { 1.0 } else { -1.0 };
        if want != self.sign && self.since_switch >= self.min_switch_s {
            self.sign = want;
            self.since_switch = 0.0;
        }
        self.sign
    }
}
