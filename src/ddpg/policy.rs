//! The trained actor as plain `f32`s, and as a [`Controller`].

use super::features::{features, joint_features};
use super::layout::{Dense, Dims, Layout};
use super::net::Net;
use crate::control::Controller;
use crate::env::{ActionMode, Env, Observation, Proprio, JOINTS};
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
    bn_scale: Vec<f32>,
    bn_shift: Vec<f32>,
    /// The actor's sizes: features in, actions out.
    dims: Dims,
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
        let dims = actor.layout.dims;
        let mut p = Policy {
            params: vec![0.0; actor.layout.len],
            stats: vec![0.0; 2 * dims.features],
            bn_scale: vec![0.0; dims.features],
            bn_shift: vec![0.0; dims.features],
            dims,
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
        let f = self.dims.features;
        for i in 0..f {
            let inv = 1.0 / (self.stats[f + i] + self.eps).sqrt();
            self.bn_scale[i] = self.params[Layout::BN_WEIGHT + i] * inv;
            self.bn_shift[i] = self.params[f + i] - self.stats[i] * self.bn_scale[i];
        }
        Ok(())
    }

    /// The actor's sizes: features in, actions out.
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// μ(s) ∈ [−1, 1] for features `s`: the first action (the 1-D mode's only one).
    pub fn act_features(&mut self, s: &[f32]) -> f64 {
        self.forward(s);
        f64::from(self.h[0].tanh())
    }

    /// μ(s) ∈ [−1, 1]ⁿ for features `s`, into `out` (one per action).
    pub fn act_into(&mut self, s: &[f32], out: &mut [f64]) {
        self.forward(s);
        for (o, h) in out.iter_mut().zip(&self.h[..self.dims.actions]) {
            *o = f64::from(h.tanh());
        }
    }

    /// The forward pass up to the output layer's pre-tanh values, left in `h`.
    fn forward(&mut self, s: &[f32]) {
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
    }
}

/// The trained policy as a [`Controller`] (`eval --controller ddpg --policy DIR`).
/// A 1-D policy acts on the paper's state ([`features`]) in either mode (in
/// the joints mode through the default joint-space mapping); a joints-mode
/// policy drives the eight motors from [`joint_features`], and needs the
/// environment's sensing for it.
pub struct Ddpg {
    policy: Policy,
    /// The joints-mode sensing of the last `act_in`/`act_joints` (what `act`, without an environment, acts on).
    proprio: Proprio,
}

impl Ddpg {
    pub fn new(policy: Policy) -> Ddpg {
        Ddpg {
            policy,
            proprio: Proprio::default(),
        }
    }

    /// The action mode the policy was trained in.
    pub fn mode(&self) -> Option<ActionMode> {
        self.policy.dims().mode()
    }

    /// The joints-mode policy's eight actions for `obs` and the sensing it last read.
    fn joints(&mut self, obs: &Observation) -> [f64; JOINTS] {
        let mut out = [0.0; JOINTS];
        self.policy
            .act_into(&joint_features(obs, &self.proprio), &mut out);
        out
    }
}

impl Controller for Ddpg {
    fn name(&self) -> &'static str {
        "ddpg"
    }

    fn reset(&mut self) {
        self.proprio = Proprio::default();
    }

    /// A 1-D policy's action; a joints-mode policy's hips, averaged.
    fn act(&mut self, obs: &Observation, _dt: f64) -> f64 {
        match self.mode() {
            Some(ActionMode::Joints) => self.joints(obs)[..4].iter().sum::<f64>() / 4.0,
            _ => self.policy.act_features(&features(obs)),
        }
    }

    fn act_in(&mut self, env: &Env<'_>, obs: &Observation, dt: f64) -> f64 {
        self.proprio = env.proprio();
        self.act(obs, dt)
    }

    fn act_joints(&mut self, env: &Env<'_>, obs: &Observation, dt: f64) -> [f64; JOINTS] {
        self.proprio = env.proprio();
        match self.mode() {
            Some(ActionMode::Joints) => self.joints(obs),
            _ => crate::env::swing_in_joints(self.act(obs, dt)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ddpg::features::FEAT_DIM;
    use crate::ddpg::hyper::Hyper;
    use crate::ddpg::net::Role;
    use crate::rng::Rng;
    use tch::Tensor;

    #[test]
    fn the_f32_policy_computes_the_torch_actor() {
        let hyper = Hyper::default();
        let mut rng = Rng::new(9);
        let actor = Net::new(Role::Actor, Dims::SWING, &[16, 12], &mut rng);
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
            let ours = policy.act_features(&batch[k * FEAT_DIM..(k + 1) * FEAT_DIM]);
            assert!(
                (ours - f64::from(expected)).abs() < 1e-6,
                "row {k}: {ours} vs {expected}"
            );
            spread = spread.max((ours - f64::from(torch[0])).abs());
        }
        assert!(spread > 1e-3, "the actions barely differ: {spread}");
    }
}
