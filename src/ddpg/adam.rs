//! Adam, written out on a network's one parameter tensor.

use super::net::Net;
use super::tensors::Tensors;
use crate::error::Result;
use tch::Tensor;

/// Adam (Kingma & Ba, PyTorch's formulation) on a network's one parameter
/// tensor, written out so that its moments can be checkpointed.
pub struct Adam {
    lr: f64,
    m: Tensor,
    v: Tensor,
    /// Updates made so far (for the bias correction).
    t: i64,
}

const ADAM_BETA1: f64 = 0.9;
const ADAM_BETA2: f64 = 0.999;
const ADAM_EPS: f64 = 1e-8;

impl Adam {
    /// Zeroed moments for `net`.
    pub fn new(net: &Net, lr: f64) -> Adam {
        Adam {
            lr,
            m: net.params().detach().zeros_like(),
            v: net.params().detach().zeros_like(),
            t: 0,
        }
    }

    /// Adds the moments to `out` as `prefix.m` and `prefix.v`; returns the
    /// step count, the one number that is not a tensor.
    pub fn save_into(&self, prefix: &str, out: &mut Tensors) -> Result<i64> {
        out.push_tensor(format!("{prefix}.m"), &self.m)?;
        out.push_tensor(format!("{prefix}.v"), &self.v)?;
        Ok(self.t)
    }

    /// The optimizer of `net` saved by [`Adam::save_into`] under `prefix`,
    /// `t` steps in, with learning rate `lr`.
    pub fn load_from(src: &Tensors, prefix: &str, net: &Net, lr: f64, t: i64) -> Result<Adam> {
        let shape = net.params().size();
        Ok(Adam {
            lr,
            m: src.tensor(&format!("{prefix}.m"), &shape)?,
            v: src.tensor(&format!("{prefix}.v"), &shape)?,
            t,
        })
    }

    /// One Adam step on `net` with the gradient `g` of its trainable numbers
    /// (flat, in its layout, as [`Net::param_gradients`] gives it).
    pub fn step(&mut self, net: &Net, g: &Tensor) {
        self.t += 1;
        let bc1 = 1.0 - ADAM_BETA1.powi(self.t as i32);
        let bc2 = 1.0 - ADAM_BETA2.powi(self.t as i32);
        tch::no_grad(|| {
            let _ = self.m.lerp_(g, 1.0 - ADAM_BETA1);
            let _ = self
                .v
                .g_mul_scalar_(ADAM_BETA2)
                .addcmul_(g, &(g * (1.0 - ADAM_BETA2)));
            let denom = (&self.v / bc2).sqrt() + ADAM_EPS;
            let _ = net
                .params()
                .shallow_clone()
                .addcdiv_(&(&self.m * (-self.lr / bc1)), &denom);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ddpg::net::Role;
    use crate::rng::Rng;
    use tch::nn::{self, OptimizerConfig};
    use tch::Kind;

    #[test]
    fn matches_tch_nn_adam_on_identical_gradients() {
        let mut rng = Rng::new(5);
        let net = Net::new(Role::Actor, crate::ddpg::Dims::SWING, &[6, 5], &mut rng);
        let lr = 1e-2;
        let mut ours = Adam::new(&net, lr);
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let w = vs.root().var_copy("w", &net.params().detach());
        let mut theirs = nn::Adam::default().build(&vs, lr).unwrap();
        let n = net.params().numel();
        let start = net.params().detach().copy();
        for step in 0..20 {
            // A gradient of its own every step: d/dθ Σ θ·g = g.
            let g: Vec<f32> = (0..n).map(|_| rng.normal() as f32).collect();
            let g = Tensor::from_slice(&g);
            ours.step(&net, &g);
            theirs.zero_grad();
            (&w * &g).sum(Kind::Float).backward();
            theirs.step();
            let gap = (net.params() - &w).abs().max().double_value(&[]);
            assert!(gap < 1e-6, "step {step}: parameters differ by {gap}");
        }
        // Twenty steps of about lr each moved the parameters: the comparison
        // was not of two optimizers that do nothing.
        let moved = (&net.params().detach() - &start)
            .abs()
            .max()
            .double_value(&[]);
        assert!(moved > 0.1, "{moved}");
        assert_eq!(ours.t, 20);
    }
}
