//! The trained actor as plain `f32`s, and as a [`Controller`].

use super::features::{features, FEAT_DIM};
use super::layout::{Dense, Layout};
use super::net::Net;
use crate::control::Controller;
use crate::env::Observation;
use crate::error::Result;

/// The trained actor as plain numbers: a forward pass without libtorch and
/// without allocating, shareable across threads. Batch norm uses the running
/// statistics (eval mode).
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// The actor's parameters, in [`Net`]'s layout.
    params: Vec<f32>,
    /// Running mean then running variance.
    stats: Vec<f32>,
    /// Batch norm folded into one scale and shift per feature.
    bn_scale: [f32; FEAT_DIM],
    bn_shift: [f32; FEAT_DIM],
    /// The actor's dense layers (its [`Layout`]).
    layers: Vec<Dense>,
    eps: f32,
    h: Vec<f32>,
    h2: Vec<f32>,
}

impl Policy {
    /// A mirror of `actor` (allocates; [`Policy::sync`] refreshes it in place).
    pub fn from_actor(actor: &Net, eps: f64) -> Result<Policy> {
        let width = actor.layout.max_width();
        let mut p = Policy {
            params: vec![0.0; actor.layout.len],
            stats: vec![0.0; 2 * FEAT_DIM],
            bn_scale: [0.0; FEAT_DIM],
            bn_shift: [0.0; FEAT_DIM],
            layers: actor.layout.layers.clone(),
            eps: eps as f32,
            h: vec![0.0; width],
            h2: vec![0.0; width],
        };
        p.sync(actor)?;
        Ok(p)
    }

    /// Copies `actor`'s current numbers in (no allocation).
    pub fn sync(&mut self, actor: &Net) -> Result<()> {
        actor.copy_numbers(&mut self.params, &mut self.stats)?;
        for i in 0..FEAT_DIM {
            let inv = 1.0 / (self.stats[FEAT_DIM + i] + self.eps).sqrt();
            self.bn_scale[i] = self.params[Layout::BN_WEIGHT + i] * inv;
            self.bn_shift[i] = self.params[Layout::BN_BIAS + i] - self.stats[i] * self.bn_scale[i];
        }
        Ok(())
    }

    /// μ(s) ∈ [−1, 1] for features `s`.
    pub fn act_features(&mut self, s: &[f32; FEAT_DIM]) -> f64 {
        for (((h, x), scale), shift) in self
            .h
            .iter_mut()
            .zip(s)
            .zip(&self.bn_scale)
            .zip(&self.bn_shift)
        {
            *h = x * scale + shift;
        }
        let last = self.layers.len() - 1;
        for (
            l,
            &Dense {
                inputs: inp,
                outputs: out,
                weight: w,
                bias: b,
            },
        ) in self.layers.iter().enumerate()
        {
            for o in 0..out {
                let row = &self.params[w + o * inp..w + (o + 1) * inp];
                let mut acc = self.params[b + o];
                for (wi, hi) in row.iter().zip(&self.h[..inp]) {
                    acc += wi * hi;
                }
                self.h2[o] = if l < last { acc.max(0.0) } else { acc };
            }
            std::mem::swap(&mut self.h, &mut self.h2);
        }
        f64::from(self.h[0].tanh())
    }
}

/// The trained policy as a [`Controller`] (`eval --controller ddpg --policy DIR`).
pub struct Ddpg {
    policy: Policy,
}

impl Ddpg {
    pub fn new(policy: Policy) -> Ddpg {
        Ddpg { policy }
    }
}

impl Controller for Ddpg {
    fn name(&self) -> &'static str {
        "ddpg"
    }

    fn reset(&mut self) {}

    fn act(&mut self, obs: &Observation, _dt: f64) -> f64 {
        self.policy.act_features(&features(obs))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ddpg::hyper::Hyper;
    use crate::ddpg::net::Role;
    use crate::rng::Rng;
    use tch::Tensor;

    #[test]
    fn the_f32_policy_computes_the_torch_actor() {
        let hyper = Hyper::default();
        let mut rng = Rng::new(9);
        let actor = Net::new(Role::Actor, &[16, 12], &mut rng);
        let rows = 64;
        let batch: Vec<f32> = (0..rows * FEAT_DIM)
            .map(|i| (rng.normal() * (1.0 + (i % FEAT_DIM) as f64)) as f32)
            .collect();
        let s = Tensor::from_slice(&batch).view([rows as i64, FEAT_DIM as i64]);
        // Training-mode passes move the batch norm's running statistics away
        // from (0, 1), so the folded scale and shift are really tested.
        for _ in 0..5 {
            let _ = actor.forward(&s, None, true, &hyper);
        }
        let torch: Vec<f32> = tch::no_grad(|| actor.forward(&s, None, false, &hyper))
            .view([rows as i64])
            .try_into()
            .unwrap();
        let mut policy = Policy::from_actor(&actor, hyper.bn_eps).unwrap();
        let mut spread = 0.0f64;
        for (k, &expected) in torch.iter().enumerate() {
            let mut row = [0.0f32; FEAT_DIM];
            row.copy_from_slice(&batch[k * FEAT_DIM..(k + 1) * FEAT_DIM]);
            let ours = policy.act_features(&row);
            assert!(
                (ours - f64::from(expected)).abs() < 1e-6,
                "row {k}: {ours} vs {expected}"
            );
            spread = spread.max((ours - f64::from(torch[0])).abs());
        }
        assert!(spread > 1e-3, "the actions barely differ: {spread}");
    }
}
