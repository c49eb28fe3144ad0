//! Where each number of a network lives in its one flat parameter vector: the
//! layout the torch network ([`super::Net`]), the plain-`f32` policy
//! ([`super::Policy`]) and the checkpoint all read, computed from the shape
//! alone.

use super::features::{FEAT_DIM, JOINT_FEAT_DIM};
use crate::env::ActionMode;
use serde::{Deserialize, Serialize};

/// The sizes of a run's networks: features in, actions out (the action
/// mode's: 8 features and 1 action in the 1-D mode, 42 and 8 in the joints mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    pub features: usize,
    pub actions: usize,
}

impl Dims {
    /// The 1-D mode's sizes (every checkpoint written before the joints mode).
    pub const SWING: Dims = Dims {
        features: FEAT_DIM,
        actions: 1,
    };

    /// The sizes of action mode `mode`.
    pub fn of(mode: ActionMode) -> Dims {
        match mode {
            ActionMode::Swing => Dims::SWING,
            ActionMode::Joints => Dims {
                features: JOINT_FEAT_DIM,
                actions: mode.dim(),
            },
        }
    }

    /// The action mode of these sizes, if one has them.
    pub fn mode(self) -> Option<ActionMode> {
        ActionMode::ALL.into_iter().find(|&m| Dims::of(m) == self)
    }

    /// The 1-D mode's sizes (left out of a checkpoint's header).
    pub fn is_swing(&self) -> bool {
        *self == Dims::SWING
    }
}

impl Default for Dims {
    fn default() -> Self {
        Dims::SWING
    }
}

/// Which of the two networks a layout is of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Role {
    /// μ(s): features → batch norm → ReLU layers → tanh, one number in [−1, 1] per action.
    Actor,
    /// Q(s, a): features → batch norm, then the action appended → ReLU layers → linear.
    Critic,
}

/// One dense layer: `outputs × inputs` weights (row-major, PyTorch's
/// `[out, in]`) at offset `weight`, then `outputs` biases at offset `bias`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dense {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: usize,
    pub bias: usize,
}

/// A network's parameter vector: the batch norm's weight (at 0) and bias (at
/// `dims.features`), then each dense layer in order, the last one the output
/// (one unit per action for the actor, one for the critic). The running
/// statistics (mean, then variance, `dims.features` each) are a second vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub role: Role,
    pub dims: Dims,
    pub layers: Vec<Dense>,
    /// Length of the parameter vector.
    pub len: usize,
}

/// Names of the two halves of the running statistics, as the checkpoint and
/// `export` call them.
pub const STATS: [&str; 2] = ["bn.running_mean", "bn.running_var"];

impl Layout {
    /// Offset of the batch norm's weight.
    pub const BN_WEIGHT: usize = 0;

    /// Offset of the batch norm's bias.
    pub fn bn_bias(&self) -> usize {
        self.dims.features
    }

    /// The layout of a `role` network of sizes `dims` with hidden layers of widths `hidden`.
    pub fn new(role: Role, dims: Dims, hidden: &[usize]) -> Layout {
        let f = dims.features;
        let mut len = 2 * f;
        let (mut inputs, out) = match role {
            Role::Actor => (f, dims.actions),
            Role::Critic => (f + dims.actions, 1),
        };
        let mut layers = Vec::with_capacity(hidden.len() + 1);
        for outputs in hidden.iter().copied().chain([out]) {
            let weight = len;
            let bias = weight + outputs * inputs;
            len = bias + outputs;
            layers.push(Dense {
                inputs,
                outputs,
                weight,
                bias,
            });
            inputs = outputs;
        }
        Layout {
            role,
            dims,
            layers,
            len,
        }
    }

    /// Every trainable tensor as (name, shape, offset), in storage order:
    /// `bn.weight`, `bn.bias`, `l0.weight`, `l0.bias`, `l1.weight`, …
    pub fn tensors(&self) -> Vec<(String, Vec<i64>, usize)> {
        let f = self.dims.features as i64;
        let mut out = vec![
            ("bn.weight".to_string(), vec![f], Self::BN_WEIGHT),
            ("bn.bias".to_string(), vec![f], self.bn_bias()),
        ];
        for (i, d) in self.layers.iter().enumerate() {
            let (o, n) = (d.outputs as i64, d.inputs as i64);
            out.push((format!("l{i}.weight"), vec![o, n], d.weight));
            out.push((format!("l{i}.bias"), vec![o], d.bias));
        }
        out
    }

    /// The widest layer input or output (the policy's scratch size).
    pub fn max_width(&self) -> usize {
        self.layers
            .iter()
            .map(|d| d.inputs.max(d.outputs))
            .max()
            .unwrap_or(0)
            .max(self.dims.features)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layers_follow_each_other_without_gaps() {
        let l = Layout::new(Role::Critic, Dims::SWING, &[4, 3]);
        let shapes: Vec<(usize, usize)> = l.layers.iter().map(|d| (d.outputs, d.inputs)).collect();
        assert_eq!(shapes, [(4, FEAT_DIM + 1), (3, 4), (1, 3)]);
        let j = Dims::of(ActionMode::Joints);
        let actor = Layout::new(Role::Actor, j, &[4]);
        let shapes: Vec<(usize, usize)> =
            actor.layers.iter().map(|d| (d.outputs, d.inputs)).collect();
        assert_eq!(shapes, [(4, JOINT_FEAT_DIM), (8, 4)]);
        let critic = Layout::new(Role::Critic, j, &[4]);
        assert_eq!(critic.layers[0].inputs, JOINT_FEAT_DIM + 8);
        assert_eq!(j.mode(), Some(ActionMode::Joints));
        let mut at = 2 * FEAT_DIM;
        for d in &l.layers {
            assert_eq!((d.weight, d.bias), (at, at + d.outputs * d.inputs));
            at = d.bias + d.outputs;
        }
        assert_eq!(l.len, at);
        let names: Vec<String> = l.tensors().into_iter().map(|t| t.0).collect();
        assert_eq!(names[..4], ["bn.weight", "bn.bias", "l0.weight", "l0.bias"]);
    }
}
