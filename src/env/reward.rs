//! The reward: a list of named, weighted terms, each a pure function of the
//! step ([`Transition`]), as MuJoCo Playground's tasks name theirs.
//!
//! Adding a term takes this file alone: a weight in [`RewardWeights`] (with
//! its default), and an entry in [`TERMS`] that reads it and computes the
//! term's value from the [`Transition`].

use super::error::invalid;
use super::observation::{leg_mount_angle, Observation};
use crate::error::Result;
use crate::robot::Rolling;
use serde::{Deserialize, Serialize};

/// The weights of the reward, one place for all of them.
///
/// Per control step: `r = −dt·(leg_angle·e² + angular_velocity·φ̇² + foot_position·x²)`
/// where `e` = [`leg_mount_angle`] is the angle of the legs' mounting
/// direction from world down (π when inverted, 0 standing), `x` the foot
/// position: the paper's three penalties. On recovery the
/// terminal step adds `recovery_bonus`. On top, a potential-based shaping term
/// (Ng, Harada & Russell 1999) `energy_shaping·(γ E(s′) − E(s))` on the rocking
/// energy E of [`crate::robot::Rolling`] pays for the work the legs pump into
/// the rocking; with γ = `shaping_discount` equal to the learner's discount it
/// leaves the best policy unchanged and only makes "swing in phase with the
/// roll" visible to learning. `action_rate` (0 by default) subtracts
/// `action_rate·|a_k − a_(k−1)|` per step, a price on chattering actions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardWeights {
    pub leg_angle: f64,
    pub angular_velocity: f64,
    pub foot_position: f64,
    pub recovery_bonus: f64,
    /// Weight of the energy shaping term (per joule of rocking energy).
    pub energy_shaping: f64,
    /// γ of the shaping term: the discount of the learner (DDPG's default).
    pub shaping_discount: f64,
    /// Weight of the action-rate penalty, per unit of |a_k − a_(k−1)| (0: none).
    #[serde(default)]
    pub action_rate: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            leg_angle: 1.0,
            angular_velocity: 0.05,
            foot_position: 0.5,
            recovery_bonus: 20.0,
            energy_shaping: 5.0,
            shaping_discount: 0.995,
            action_rate: 0.0,
        }
    }
}

/// Largest |weight| accepted: far above any useful weight, small enough that
/// no reward of a finite episode overflows to infinity.
pub const MAX_WEIGHT: f64 = 1e6;

impl RewardWeights {
    /// Every weight finite and at most [`MAX_WEIGHT`] in size; the shaping
    /// discount in [0, 1].
    pub(super) fn validate(&self) -> Result<()> {
        for term in &TERMS {
            let w = (term.weight)(self);
            if !(w.is_finite() && w.abs() <= MAX_WEIGHT) {
                return Err(invalid(
                    term.name,
                    format!(
                        "reward weight `{}` must be finite and at most {MAX_WEIGHT} in size, got {w}",
                        term.name
                    ),
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.shaping_discount) {
            return Err(invalid(
                "shaping_discount",
                format!(
                    "`shaping_discount` must be in [0, 1], got {}",
                    self.shaping_discount
                ),
            ));
        }
        Ok(())
    }
}

/// What one control step did, as the reward terms see it.
pub struct Transition<'a> {
    /// The observation before the step and after it (true, without sensor noise).
    pub prev: &'a Observation,
    pub obs: &'a Observation,
    /// |a_k − a_(k−1)|: how much the chosen action changed.
    pub action_change: f64,
    /// The step ended the episode recovered.
    pub terminated: bool,
    /// The rocking model whose energy the shaping term reads.
    pub rolling: &'a Rolling,
    /// The shaping discount γ.
    pub discount: f64,
}

/// How a term's weighted value enters the reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Per {
    /// A rate: multiplied by −dt (a penalty per second of the control period).
    SecondPenalty,
    /// Added as it is, once per control step.
    Step,
}

/// One named term: its weight in [`RewardWeights`] and its value for a step.
pub struct Term {
    /// The term's name, also its weight's field name in [`RewardWeights`].
    pub name: &'static str,
    /// Its weight.
    pub weight: fn(&RewardWeights) -> f64,
    /// Its unweighted value for the step.
    pub value: fn(&Transition<'_>) -> f64,
    /// How it enters the reward.
    pub per: Per,
}

/// Every term of the reward, in the order they are summed.
pub const TERMS: [Term; 6] = [
    Term {
        name: "leg_angle",
        weight: |w| w.leg_angle,
        value: |t| {
            let e = leg_mount_angle(t.obs.phi);
            e * e
        },
        per: Per::SecondPenalty,
    },
    Term {
        name: "angular_velocity",
        weight: |w| w.angular_velocity,
        value: |t| t.obs.phi_dot.powi(2),
        per: Per::SecondPenalty,
    },
    Term {
        name: "foot_position",
        weight: |w| w.foot_position,
        value: |t| t.obs.x.powi(2),
        per: Per::SecondPenalty,
    },
    Term {
        name: "energy_shaping",
        weight: |w| w.energy_shaping,
        value: |t| {
            t.discount * t.rolling.energy(t.obs.phi, t.obs.phi_dot)
                - t.rolling.energy(t.prev.phi, t.prev.phi_dot)
        },
        per: Per::Step,
    },
    Term {
        name: "action_rate",
        weight: |w| w.action_rate,
        value: |t| -t.action_change,
        per: Per::Step,
    },
    Term {
        name: "recovery_bonus",
        weight: |w| w.recovery_bonus,
        value: |t| if t.terminated { 1.0 } else { 0.0 },
        per: Per::Step,
    },
];

/// The reward of one control step of period `dt`: the rate terms summed in
/// order and multiplied by −dt, then each per-step term added in order.
pub fn reward(w: &RewardWeights, t: &Transition<'_>, dt: f64) -> f64 {
    let weighted = |term: &Term| (term.weight)(w) * (term.value)(t);
    let penalty = TERMS
        .iter()
        .filter(|term| term.per == Per::SecondPenalty)
        .map(weighted)
        .reduce(|a, b| a + b)
        .unwrap_or(0.0);
    TERMS
        .iter()
        .filter(|term| term.per == Per::Step)
        .map(weighted)
        .fold(-dt * penalty, |r, v| r + v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_weight_is_a_named_term() {
        let json = serde_json::to_value(RewardWeights::default()).unwrap();
        let mut names: Vec<&str> = TERMS.iter().map(|t| t.name).collect();
        names.push("shaping_discount");
        names.sort_unstable();
        let mut keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        keys.sort_unstable();
        assert_eq!(names, keys);
    }
}
