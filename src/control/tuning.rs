//! What the classical controllers' constants are derived from: the rocking
//! period, the edge angle and the energy to reach the edge, measured on the
//! loaded model (docs/robot.md, "What is derived from the model").
//!
//! Every gain was tuned on `mjcf/robot.xml` (the [`REFERENCE`]). On another
//! robot, a time scales with its rocking period, an angle with its edge angle
//! and a gain per joule with the inverse of its edge energy, each then put on
//! a grid of 0.01 (s, rad, 1/s, 1/J). The grid is what keeps robot.xml's own
//! constants exactly those it was tuned with: its measured quantities are
//! within a fraction of a percent of the reference's, so every scaled
//! constant lands back on the tuned value.

use crate::env::{Env, EnvConfig, Start};
use crate::error::{Error, Result};
use crate::robot::Robot;
use crate::sim::Model;

/// The model quantities the constants scale with.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Tuning {
    /// Free rocking period, measured from a 5° release (s), on a 0.01 s grid.
    pub period_s: f64,
    /// Roll at which the shell's edge touches the ground (rad).
    pub edge_angle: f64,
    /// Rocking energy of a rest at the edge angle, M g d (1 − cos φ_edge) (J).
    pub edge_energy_j: f64,
}

/// `mjcf/robot.xml`'s quantities, which every controller was tuned on.
pub const REFERENCE: Tuning = Tuning {
    period_s: 2.9,
    edge_angle: 1.388,
    edge_energy_j: 6.95,
};

impl Tuning {
    /// Measures the model: 15 s of free rocking after a 5° release, and the
    /// shell's geometry and rolling parameters from [`Robot`].
    pub fn measure(model: &Model, robot: &Robot) -> Result<Tuning> {
        Tuning::with_period(
            model,
            robot,
            measure_period(model, robot, 5f64.to_radians())?,
        )
    }

    /// [`Tuning::measure`] with the period already measured (s).
    pub fn with_period(model: &Model, robot: &Robot, period: f64) -> Result<Tuning> {
        let rolling = robot.rolling(model)?;
        Ok(Tuning {
            period_s: on_grid(period),
            edge_angle: robot.edge_angle,
            edge_energy_j: rolling.energy(robot.edge_angle, 0.0),
        })
    }

    /// The rocking frequency 2π / T (rad/s).
    pub fn omega(&self) -> f64 {
        std::f64::consts::TAU / self.period_s
    }

    /// A duration tuned on the reference (s), scaled by the rocking period.
    pub fn time(&self, reference_s: f64) -> f64 {
        on_grid(reference_s * self.period_s / REFERENCE.period_s)
    }

    /// A rate tuned on the reference (per s), scaled by the rocking frequency.
    pub fn rate(&self, reference_per_s: f64) -> f64 {
        on_grid(reference_per_s * REFERENCE.period_s / self.period_s)
    }

    /// A roll angle tuned on the reference (rad), scaled by the edge angle.
    pub fn angle(&self, reference_rad: f64) -> f64 {
        on_grid(reference_rad * self.edge_angle / REFERENCE.edge_angle)
    }

    /// A gain per joule of rocking energy tuned on the reference, scaled by
    /// the inverse of the edge energy.
    pub fn per_joule(&self, reference: f64) -> f64 {
        on_grid(reference * REFERENCE.edge_energy_j / self.edge_energy_j)
    }
}

/// `x` on the 0.01 grid: `n / 100` is the same `f64` as the literal with two
/// decimals, so a constant that scales back onto its tuned value is that value.
fn on_grid(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

/// Period of the free rocking (s): mean time between successive positive
/// peaks of φ after releasing the robot at `roll` with zero action.
pub fn measure_period(model: &Model, robot: &Robot, roll: f64) -> Result<f64> {
    let cfg = EnvConfig {
        time_limit_s: 15.0,
        ..EnvConfig::default()
    };
    let mut env = Env::new(model, robot, cfg)?;
    let mut prev = env.reset(Start::Pose {
        roll,
        roll_rate: 0.0,
        legs: [0.0; 4],
    })?;
    let mut peaks = Vec::new();
    loop {
        let step = env.step(0.0)?;
        // A peak: the rate turns from positive to non-positive with φ > 0.
        if prev.phi_dot > 0.0 && step.obs.phi_dot <= 0.0 && step.obs.phi > 0.0 {
            // Interpolate the zero of φ̇ within the step.
            let frac = prev.phi_dot / (prev.phi_dot - step.obs.phi_dot);
            peaks.push(step.info.t - env.dt() * (1.0 - frac));
        }
        prev = step.obs;
        if step.terminated || step.truncated {
            break;
        }
    }
    if peaks.len() < 2 {
        return Err(Error::new(
            "the robot does not rock: fewer than two peaks of roll in 15 s",
        ));
    }
    Ok((peaks[peaks.len() - 1] - peaks[0]) / (peaks.len() - 1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_scales_onto_its_own_constants_and_others_scale() {
        for x in [0.1, 0.3, 0.5, 1.0, 1.4, 2.0] {
            assert_eq!(REFERENCE.time(x), x);
            assert_eq!(REFERENCE.rate(x), x);
            assert_eq!(REFERENCE.angle(x), x);
            assert_eq!(REFERENCE.per_joule(x), x);
        }
        let half = Tuning {
            period_s: 1.45,
            edge_angle: 0.694,
            edge_energy_j: 3.475,
        };
        assert_eq!(half.time(0.3), 0.15);
        assert_eq!(half.rate(0.5), 1.0);
        assert_eq!(half.angle(1.0), 0.5);
        assert_eq!(half.per_joule(0.2), 0.4);
        assert!((half.omega() - 2.0 * REFERENCE.omega()).abs() < 1e-12);
    }
}
