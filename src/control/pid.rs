//! PID on the rocking amplitude: the paper's classical baseline, made to work.
//!
//! A PID cannot pump a stable rocker by regulating φ to a set-point (the rest
//! is where it already is), so the loop closes on the *amplitude* of the
//! rocking instead: `e = A* − A`, with `A = √(φ² + (φ̇/ω)²)` the phase-plane
//! amplitude at the rocking frequency ω. The PID output sets how hard the legs
//! swing, and the debounced sign of φ̇ sets the direction (in phase with the
//! roll rate, which is what pumps energy in). The integral term is what gets
//! past the stall near 80° that plain sign pumping suffers: while the
//! amplitude stops growing, the effort keeps rising. Then the shared
//! kick/fold/push-up tail stands the robot up.

use super::finisher::{Finisher, FinisherGains, RateSign};
use super::Controller;
use crate::env::Observation;

/// Gains of the PID controller (tuning: `docs/controllers.md`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PidGains {
    /// Target amplitude A* (rad), above the kick threshold.
    pub target_amplitude: f64,
    /// Proportional gain (action per rad of amplitude error).
    pub kp: f64,
    /// Integral gain (action per rad·s).
    pub ki: f64,
    /// Derivative gain (action per rad/s of amplitude change).
    pub kd: f64,
    /// Largest swing effort (fraction of full action).
    pub max_effort: f64,
    /// Rocking frequency ω used for the amplitude (rad/s): 2π / 2.9 s.
    pub omega: f64,
    /// Debounce of the roll-rate sign (s).
    pub min_switch_s: f64,
    #[serde(skip)]
    pub finisher: FinisherGains,
}

impl Default for PidGains {
    fn default() -> Self {
        PidGains {
            target_amplitude: 1.4,
            kp: 0.15,
            ki: 0.05,
            kd: 0.0,
            max_effort: 0.6,
            omega: std::f64::consts::TAU / 2.9,
            min_switch_s: 0.3,
            finisher: FinisherGains::default(),
        }
    }
}

/// The PID controller.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: PidGains,
    finisher: Finisher,
    sign: RateSign,
    integral: f64,
    prev_error: Option<f64>,
}

impl Pid {
    pub fn new(gains: PidGains) -> Pid {
        Pid {
            gains,
            finisher: Finisher::new(gains.finisher),
            sign: RateSign::new(gains.min_switch_s),
            integral: 0.0,
            prev_error: None,
        }
    }
}

impl Controller for Pid {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn reset(&mut self) {
        self.finisher.reset();
        self.sign.reset();
        self.integral = 0.0;
        self.prev_error = None;
    }

    fn act(&mut self, obs: &Observation, dt: f64) -> f64 {
        let g = &self.gains;
        let sign = self.sign.update(obs.phi_dot, dt);
        if let Some(a) = self.finisher.act(obs, dt) {
            return a;
        }
        let amplitude = obs.phi.hypot(obs.phi_dot / g.omega);
        let error = g.target_amplitude - amplitude;
        let derivative = self.prev_error.map_or(0.0, |p| (error - p) / dt);
        self.prev_error = Some(error);
        let unclamped = g.kp * error + g.ki * (self.integral + error * dt) + g.kd * derivative;
        // Anti-windup: integrate only while the output is not saturated.
        if unclamped.abs() < g.max_effort {
            self.integral += error * dt;
        }
        unclamped.clamp(0.0, g.max_effort) * sign
    }
}
