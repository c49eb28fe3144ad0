//! The two networks as flat tensors: the actor μ(s) and the critic Q(s, a).

use super::hyper::Hyper;
pub use super::layout::Role;
use super::layout::{Dims, Layout, STATS};
use super::tensors::Tensors;
use crate::error::{Error, ErrorKind, Result};
use crate::rng::Rng;
use tch::Tensor;

/// An MLP with batch normalization of its state input. Its trainable numbers
/// live in ONE tensor (so Adam and the soft update are a few whole-tensor
/// operations), laid out by its [`Layout`]; the running statistics are a
/// second tensor. The forward pass reads the numbers through `parts`, one
/// autograd leaf per weight and bias sharing the flat tensor's storage, made
/// once: no view of the flat tensor is made per forward pass, and a gradient
/// is one per part, concatenated ([`Net::param_gradients`], its backward
/// pass written out in `backprop`).
pub struct Net {
    pub role: Role,
    params: Tensor,
    /// The parts of `params` in the order of [`Layout::tensors`] (bn.weight,
    /// bn.bias, then each layer's weight and bias): leaves over its storage.
    parts: Vec<Tensor>,
    stats: Tensor,
    /// Where each number of `params` is.
    pub layout: Layout,
}

impl Net {
    /// A freshly initialized network: PyTorch's default uniform ±1/√fan_in for
    /// the hidden layers, ±3·10⁻³ for the output layer (Lillicrap et al.),
    /// batch norm as identity, all drawn from `rng`.
    pub fn new(role: Role, dims: Dims, hidden: &[usize], rng: &mut Rng) -> Net {
        let layout = Layout::new(role, dims, hidden);
        let f = dims.features;
        let mut values = Vec::with_capacity(layout.len);
        values.extend(std::iter::repeat_n(1.0f32, f));
        values.extend(std::iter::repeat_n(0.0f32, f));
        let last = layout.layers.len() - 1;
        for (i, d) in layout.layers.iter().enumerate() {
            let bound = if i == last {
                3e-3
            } else {
                1.0 / (d.inputs as f64).sqrt()
            };
            // Weights, then biases: the layout's order.
            let n = d.outputs * d.inputs + d.outputs;
            values.extend((0..n).map(|_| rng.range(-bound, bound) as f32));
        }
        let stats: Vec<f32> = [vec![0.0; f], vec![1.0; f]].concat();
        Net::of(
            role,
            Tensor::from_slice(&values),
            Tensor::from_slice(&stats),
            layout,
            true,
        )
    }

    /// The network of `role` with trainable numbers `params` and running
    /// statistics `stats` laid out by `layout`; `trainable`: whether
    /// gradients are taken with respect to its parts.
    fn of(role: Role, params: Tensor, stats: Tensor, layout: Layout, trainable: bool) -> Net {
        let parts = layout
            .tensors()
            .into_iter()
            .map(|(_, shape, offset)| {
                params
                    .narrow(0, offset as i64, shape.iter().product())
                    .view(shape.as_slice())
                    .detach()
                    .set_requires_grad(trainable)
            })
            .collect();
        Net {
            role,
            params,
            parts,
            stats,
            layout,
        }
    }

    /// Network `prefix` of `src` (saved by [`Net::save_into`]), checked
    /// against the shapes a `role` network of sizes `dims` with hidden widths
    /// `hidden` has.
    pub fn load_from(
        src: &Tensors,
        prefix: &str,
        role: Role,
        dims: Dims,
        hidden: &[usize],
    ) -> Result<Net> {
        let layout = Layout::new(role, dims, hidden);
        let f = dims.features;
        let tensors = layout.tensors();
        let mut params = Vec::with_capacity(layout.len);
        for (name, shape, _) in &tensors {
            params.extend_from_slice(src.data(&format!("{prefix}.{name}"), shape)?);
        }
        let mut stats = Vec::with_capacity(2 * f);
        for name in STATS {
            stats.extend_from_slice(src.data(&format!("{prefix}.{name}"), &[f as i64])?);
        }
        let expected = tensors.len() + STATS.len();
        let found = src.count_under(prefix);
        if found != expected {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                "{prefix} has {found} tensors, expected {expected} (a network of another depth?)"
            ),
            ));
        }
        Ok(Net::of(
            role,
            Tensor::from_slice(&params),
            Tensor::from_slice(&stats),
            layout,
            true,
        ))
    }

    /// Adds every tensor of [`Net::named`] to `out` as `prefix.name`.
    pub fn save_into(&self, prefix: &str, out: &mut Tensors) -> Result<()> {
        for (name, t) in self.named() {
            out.push_tensor(format!("{prefix}.{name}"), &t)?;
        }
        Ok(())
    }

    /// The trainable numbers: the one tensor an optimizer updates (in
    /// place, under `no_grad`; the parts see the change).
    pub fn params(&self) -> &Tensor {
        &self.params
    }

    /// The gradient of the scalar `loss` with respect to the trainable
    /// numbers of each of `nets`, each flat in its `params`' layout: one
    /// backward pass through `loss`'s graph (which it frees). The reference
    /// the written-out backward passes (`backprop`) are held to.
    #[cfg(test)]
    pub fn gradients(loss: &Tensor, nets: &[&Net]) -> Result<Vec<Tensor>> {
        let inputs: Vec<&Tensor> = nets.iter().flat_map(|n| &n.parts).collect();
        let mut grads = Tensor::f_run_backward(&[loss], &inputs, false, false)?.into_iter();
        nets.iter()
            .map(|n| {
                let flat: Vec<Tensor> = grads
                    .by_ref()
                    .take(n.parts.len())
                    .map(|g| g.f_reshape([-1]))
                    .collect::<std::result::Result<_, _>>()?;
                Ok(Tensor::f_cat(&flat, 0)?)
            })
            .collect()
    }

    /// Whether gradients flow to the trainable numbers (off: the network is a
    /// fixed function, as the critic is in the actor's update).
    #[cfg(test)]
    pub fn set_trainable(&self, on: bool) {
        for p in &self.parts {
            let _ = p.set_requires_grad(on);
        }
    }

    /// Copies the trainable numbers into `params` and the running statistics
    /// into `stats` (which must have the layout's lengths).
    pub fn copy_numbers(&self, params: &mut [f32], stats: &mut [f32]) -> Result<()> {
        self.params.f_copy_data(params, params.len())?;
        self.stats.f_copy_data(stats, stats.len())?;
        Ok(())
    }

    /// Every tensor by name (views; the running statistics after `bn.bias`),
    /// for checkpoints and export.
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let f = self.layout.dims.features as i64;
        let mut out: Vec<(String, Tensor)> = self
            .layout
            .tensors()
            .into_iter()
            .zip(&self.parts)
            .map(|((name, _, _), part)| (name, part.detach()))
            .collect();
        out.insert(2, (STATS[0].into(), self.stats.narrow(0, 0, f)));
        out.insert(3, (STATS[1].into(), self.stats.narrow(0, f, f)));
        out
    }

    /// The network's output for a batch of features `s` [n, features] (and
    /// actions `a` [n, actions] for the critic). `train` uses the batch's statistics
    /// and updates the running ones; otherwise the running ones are used, so
    /// each row's output depends on that row alone.
    pub fn forward(&self, s: &Tensor, a: Option<&Tensor>, train: bool, hyper: &Hyper) -> Tensor {
        let out = self.last_linear(s, a, train, hyper);
        match self.role {
            Role::Actor => out.tanh(),
            Role::Critic => out,
        }
    }

    /// [`Net::forward`] without the actor's final tanh.
    pub fn last_linear(
        &self,
        s: &Tensor,
        a: Option<&Tensor>,
        train: bool,
        hyper: &Hyper,
    ) -> Tensor {
        let mut h = self.batch_norm(s, train, hyper);
        if let (Role::Critic, Some(a)) = (self.role, a) {
            h = Tensor::cat(&[&h, a], 1);
        }
        let last = self.layout.layers.len() - 1;
        for l in 0..=last {
            let (w, b) = self.layer(l);
            h = h.linear(w, Some(b));
            if l < last {
                h = h.relu();
            }
        }
        h
    }

    /// The batch norm of the features `s` (`train` as in [`Net::forward`]).
    pub(super) fn batch_norm(&self, s: &Tensor, train: bool, hyper: &Hyper) -> Tensor {
        let f = self.layout.dims.features as i64;
        let (mean, var) = (self.stats.narrow(0, 0, f), self.stats.narrow(0, f, f));
        s.batch_norm(
            Some(&self.parts[0]),
            Some(&self.parts[1]),
            Some(&mean),
            Some(&var),
            train,
            hyper.bn_momentum,
            hyper.bn_eps,
            false,
        )
    }

    /// Dense layer `l`'s weight [out, in] and bias [out].
    pub(super) fn layer(&self, l: usize) -> (&Tensor, &Tensor) {
        (&self.parts[2 + 2 * l], &self.parts[3 + 2 * l])
    }

    /// Part `i` of the trainable numbers (0: bn.weight, 1: bn.bias).
    pub(super) fn part(&self, i: usize) -> &Tensor {
        &self.parts[i]
    }

    /// A copy with its own storage and no gradient (for the target networks).
    pub fn detached_copy(&self) -> Net {
        Net::of(
            self.role,
            self.params.detach().copy(),
            self.stats.copy(),
            self.layout.clone(),
            false,
        )
    }

    /// Polyak averaging, running statistics included: self ← τ·src + (1 − τ)·self.
    pub fn soft_update(&mut self, src: &Net, tau: f64) {
        tch::no_grad(|| {
            let _ = self.params.lerp_(&src.params, tau);
            let _ = self.stats.lerp_(&src.stats, tau);
        });
    }
}
