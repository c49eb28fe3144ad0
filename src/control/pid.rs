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
use super::tuning::Tuning;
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
    /// Rocking frequency ω used for the amplitude (rad/s): 2π / the measured period.
    pub omega: f64,
    /// Debounce of the roll-rate sign (s).
    pub min_switch_s: f64,
    #[serde(skip)]
    pub finisher: FinisherGains,
}

impl PidGains {
    /// The gains for the robot measured as `t` (robot.xml's, scaled: [`Tuning`]):
    /// the target amplitude 1.4 rad just past the edge, the integral gain
    /// per rad·s and the debounce with the rocking period.
    pub fn tuned(t: &Tuning) -> PidGains {
        PidGains {
            target_amplitude: t.angle(1.4),
            kp: 0.15,
            ki: t.rate(0.05),
            kd: 0.0,
            max_effort: 0.6,
            omega: t.omega(),
            min_switch_s: t.time(0.3),
            finisher: FinisherGains::tuned(t),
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
        // Anti-windup (conditional integration): the integral does not grow
        // while the output is held at the cap, nor shrink while it is held at
        // zero, the two ends of `[0, max_effort]`.
        let at_cap = unclamped >= g.max_effort && error > 0.0;
        let at_zero = unclamped <= 0.0 && error < 0.0;
        if !(at_cap || at_zero) {
            self.integral += error * dt;
        }
        unclamped.clamp(0.0, g.max_effort) * sign
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An observation of rocking amplitude `amplitude` (at φ = 0, rolling
    /// positively), far from the finisher's kick angle.
    fn rocking(amplitude: f64, g: &PidGains) -> Observation {
        Observation {
            phi_dot: amplitude * g.omega,
            ..Observation::default()
        }
    }

    #[test]
    fn the_integral_does_not_wind_up_at_either_end_of_the_output() {
        let g = PidGains::tuned(&crate::control::tuning::REFERENCE);
        let dt = 0.02;
        let mut pid = Pid::new(g);
        // Ten seconds above the target amplitude: the output is held at 0.
        for _ in 0..500 {
            assert_eq!(pid.act(&rocking(g.target_amplitude + 0.5, &g), dt), 0.0);
        }
        // Back below it: the first action is the proportional term plus one
        // step of integral, as from a fresh controller, not cut by a negative
        // integral wound up while the output was at zero.
        let below = rocking(g.target_amplitude - 0.5, &g);
        let fresh = Pid::new(g).act(&below, dt);
        let first = pid.act(&below, dt);
        assert!(fresh > 0.07, "{fresh}");
        assert!((first - fresh).abs() < 1e-12, "{first} vs {fresh}");
        // Far below the target for long: the output sits at the cap, and the
        // integral stops growing there, so it leaves the cap within one step
        // of the error turning negative.
        let mut pid = Pid::new(g);
        for _ in 0..2_000 {
            pid.act(&rocking(0.1, &g), dt);
        }
        assert_eq!(pid.act(&rocking(0.1, &g), dt), g.max_effort);
        let over = pid.act(&rocking(g.target_amplitude + 0.5, &g), dt);
        assert!(over < g.max_effort, "{over}");
    }
}
