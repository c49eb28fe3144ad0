//! Where each number of a network lives in its one flat parameter vector: the
//! layout the torch network ([`super::Net`]), the plain-`f32` policy
//! ([`super::Policy`]) and the checkpoint all read, computed from the shape
//! alone.

use super::features::FEAT_DIM;

/// Which of the two networks a layout is of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Role {
    /// μ(s): features → batch norm → ReLU layers → tanh, one action in [−1, 1].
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
/// [`FEAT_DIM`]), then each dense layer in order, the last one the output
/// (one unit). The running statistics (mean, then variance, [`FEAT_DIM`] each)
/// are a second vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub role: Role,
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
    pub const BN_BIAS: usize = FEAT_DIM;

    /// The layout of a `role` network with hidden layers of widths `hidden`.
    pub fn new(role: Role, hidden: &[usize]) -> Layout {
        let mut len = 2 * FEAT_DIM;
        let mut inputs = FEAT_DIM + usize::from(role == Role::Critic);
        let mut layers = Vec::with_capacity(hidden.len() + 1);
        for outputs in hidden.iter().copied().chain([1]) {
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
        Layout { role, layers, len }
    }

    /// Every trainable tensor as (name, shape, offset), in storage order:
    /// `bn.weight`, `bn.bias`, `l0.weight`, `l0.bias`, `l1.weight`, …
    pub fn tensors(&self) -> Vec<(String, Vec<i64>, usize)> {
        let f = FEAT_DIM as i64;
        let mut out = vec![
            ("bn.weight".to_string(), vec![f], Self::BN_WEIGHT),
            ("bn.bias".to_string(), vec![f], Self::BN_BIAS),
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
            .max(FEAT_DIM)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layers_follow_each_other_without_gaps() {
        let l = Layout::new(Role::Critic, &[4, 3]);
        let shapes: Vec<(usize, usize)> = l.layers.iter().map(|d| (d.outputs, d.inputs)).collect();
        assert_eq!(shapes, [(4, FEAT_DIM + 1), (3, 4), (1, 3)]);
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
