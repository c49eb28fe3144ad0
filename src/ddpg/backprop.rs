//! The two networks' backward passes written out: for each op, the formula
//! PyTorch's autograd uses for it (the derivatives of `addmm`, `relu`,
//! `tanh`, `pow` and `mean`), in its order, so the gradients are bit for bit
//! the ones autograd takes through a recorded graph (`Net::gradients`, the
//! reference the test below holds them to), without recording one: a
//! forward pass here runs under `no_grad` and keeps only each layer's input.
//! Only the batch norm's two parameter vectors still go through autograd, on
//! a graph of one node, because tch does not expose libtorch's batch-norm
//! backward kernel.

use super::hyper::Hyper;
use super::net::{Net, Role};
use crate::error::Result;
use tch::{Kind, Tensor};

/// What a forward pass keeps for its backward pass.
pub struct Tape {
    /// Each dense layer's input, in order. The first is the batch norm's
    /// output (for the critic with the action appended), tracked back to the
    /// batch norm's parameters in a training pass ([`Net::taped`]'s `train`);
    /// a later one is the ReLU output of the layer before.
    inputs: Vec<Tensor>,
    /// The last layer's output (the actor's before its tanh).
    pub out: Tensor,
}

impl Net {
    /// [`Net::last_linear`] kept for a backward pass: the same numbers, and
    /// the same update of the running statistics when `train`. Only a
    /// training pass can be asked for [`Net::param_gradients`]; either can
    /// be asked for [`Net::action_gradient`].
    pub fn taped(&self, s: &Tensor, a: Option<&Tensor>, train: bool, hyper: &Hyper) -> Tape {
        let first = || {
            let normed = self.batch_norm(s, train, hyper);
            match (self.role, a) {
                (Role::Critic, Some(a)) => Tensor::cat(&[&normed, a], 1),
                _ => normed,
            }
        };
        let mut h = if train { first() } else { tch::no_grad(first) };
        tch::no_grad(|| {
            let last = self.layout.layers.len() - 1;
            let mut inputs = Vec::with_capacity(last + 1);
            for l in 0..=last {
                let (w, b) = self.layer(l);
                let out = h.linear(w, Some(b));
                inputs.push(h);
                h = if l < last { out.relu() } else { out };
            }
            Tape { inputs, out: h }
        })
    }

    /// Back through the dense layers from `grad_out` (d loss / d out):
    /// each layer's weight and bias gradients if `params` (last layer
    /// first), and d loss / d the first layer's input.
    fn back_dense(&self, tape: &Tape, grad_out: Tensor, params: bool) -> (Vec<Tensor>, Tensor) {
        tch::no_grad(|| {
            let mut grads = Vec::new();
            let mut g = grad_out;
            for l in (0..tape.inputs.len()).rev() {
                let x = &tape.inputs[l];
                let (w, _) = self.layer(l);
                if params {
                    // addmm(b, x, wᵀ): d wᵀ = xᵀ g, taken as (gᵀ x)ᵀ since wᵀ is
                    // column-major, transposed back; d b = Σ over the batch.
                    grads.push(g.sum_dim_intlist([0i64].as_slice(), true, Kind::Float));
                    grads.push(g.tr().mm(x));
                }
                // d x = g (wᵀ)ᵀ = g w; then back through the ReLU that made x.
                let dx = g.mm(w);
                g = if l > 0 {
                    x.threshold_backward(&dx, 0.0)
                } else {
                    dx
                };
            }
            grads.reverse();
            (grads, g)
        })
    }

    /// The gradient of a loss with respect to the trainable numbers, flat in
    /// their layout, from `grad_out` = d loss / d `tape.out`; `tape` from a
    /// training pass of [`Net::taped`].
    pub fn param_gradients(&self, tape: &Tape, grad_out: Tensor) -> Result<Tensor> {
        let (dense, dx) = self.back_dense(tape, grad_out, true);
        // The batch norm's parameters through autograd: d/dθ of Σ x₀·g is
        // exactly the backward of x₀ from g (the product's backward
        // multiplies g by ones; the critic's concatenation hands the batch
        // norm its columns, as in the recorded graph).
        let pull = (&tape.inputs[0] * dx).sum(Kind::Float);
        let bn = Tensor::f_run_backward(&[pull], &[self.part(0), self.part(1)], false, false)?;
        let flat: Vec<Tensor> = bn
            .iter()
            .chain(&dense)
            .map(|g| g.f_reshape([-1]))
            .collect::<std::result::Result<_, _>>()?;
        Ok(Tensor::f_cat(&flat, 0)?)
    }

    /// The critic's d loss / d a (the action columns of its first layer's
    /// input) from `grad_q` = d loss / d Q; its weights are held fixed.
    pub fn action_gradient(&self, tape: &Tape, grad_q: Tensor) -> Tensor {
        let (_, dx) = self.back_dense(tape, grad_q, false);
        let f = self.layout.dims.features as i64;
        dx.narrow(1, f, self.layout.dims.actions as i64)
    }
}

/// d mean(d²) / d d for a batch of differences `d` [n, 1] as autograd takes
/// it: mean's backward (1/n, expanded), then pow's, grad · (2 · d¹).
pub fn mean_square_backward(d: &Tensor) -> Tensor {
    let n = d.numel() as i64;
    let mean = Tensor::ones([], (Kind::Float, d.device())).expand(d.size(), false) / n;
    mean * (d.pow_tensor_scalar(1.0) * 2.0)
}

/// d (−mean(q)) / d q for a batch `q` [n, 1] as autograd takes it: neg's
/// backward, then mean's.
pub fn neg_mean_backward(q: &Tensor) -> Tensor {
    let n = q.numel() as i64;
    Tensor::ones([], (Kind::Float, q.device()))
        .neg()
        .expand(q.size(), false)
        / n
}

/// d (c · mean(x²)) / d x for the actor's pre-tanh penalty, as autograd takes
/// it: the scalar product's backward (c), mean's (1/numel, expanded), pow's.
pub fn penalty_backward(x: &Tensor, c: f64) -> Tensor {
    let n = x.numel() as i64;
    let scaled = Tensor::ones([], (Kind::Float, x.device())) * c;
    (scaled.expand(x.size(), false) / n) * (x.pow_tensor_scalar(1.0) * 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ddpg::Dims;
    use crate::rng::Rng;

    /// `n` rows of `cols` normal numbers from `rng`.
    fn batch(rng: &mut Rng, n: usize, cols: usize, scale: f64) -> Tensor {
        let v: Vec<f32> = (0..n * cols)
            .map(|_| (scale * rng.normal()) as f32)
            .collect();
        Tensor::from_slice(&v).view([n as i64, cols as i64])
    }

    /// Two networks with the same numbers: one for autograd, one by hand.
    fn twins(role: Role, dims: Dims, hidden: &[usize]) -> (Net, Net) {
        let net = |seed| Net::new(role, dims, hidden, &mut Rng::new(seed));
        (net(7), net(7))
    }

    fn bits(t: &Tensor) -> Vec<u32> {
        Vec::<f32>::try_from(t.reshape([-1]))
            .unwrap()
            .iter()
            .map(|x| x.to_bits())
            .collect()
    }

    fn assert_same(what: &str, a: &Tensor, b: &Tensor) {
        let (a, b) = (bits(a), bits(b));
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
        assert_eq!(differ, 0, "{what}: {differ} of {} numbers differ", a.len());
    }

    /// The critic's regression loss, the actor's loss through a fixed critic
    /// (with and without the pre-tanh penalty), in both action modes'
    /// sizes and at a batch that is not a power of two: every gradient, the
    /// losses and the running statistics are bit for bit autograd's.
    #[test]
    fn the_written_out_backward_passes_are_autograds_bit_for_bit() {
        let hyper = Hyper::default();
        let joints = Dims {
            features: 42,
            actions: 8,
        };
        for (dims, n, penalty) in [
            (Dims::SWING, 256, 0.0),
            (Dims::SWING, 100, 0.05),
            (joints, 256, 0.1),
            (joints, 37, 0.0),
        ] {
            let mut rng = Rng::new(n as u64);
            let (f, na) = (dims.features, dims.actions);
            let s = batch(&mut rng, n, f, 1.0);
            let a = batch(&mut rng, n, na, 0.5).clamp(-1.0, 1.0);
            let y = batch(&mut rng, n, 1, 3.0);

            // Critic: d mean((Q(s, a) − y)²).
            let (c_ref, c) = twins(Role::Critic, dims, &hyper.critic_hidden);
            let loss_ref = (c_ref.forward(&s, Some(&a), true, &hyper) - &y)
                .square()
                .mean(Kind::Float);
            let g_ref = Net::gradients(&loss_ref, &[&c_ref]).unwrap().remove(0);
            let tape = c.taped(&s, Some(&a), true, &hyper);
            let d = tch::no_grad(|| &tape.out - &y);
            let loss = tch::no_grad(|| d.square().mean(Kind::Float));
            let g = c.param_gradients(&tape, mean_square_backward(&d)).unwrap();
            assert_same("critic loss", &loss_ref.detach(), &loss);
            assert_same("critic gradient", &g_ref, &g);
            let stats = |net: &Net| net.named().into_iter().map(|(_, t)| t).collect::<Vec<_>>();
            for (x, y) in stats(&c_ref).iter().zip(&stats(&c)) {
                assert_same("critic numbers and statistics", x, y);
            }

            // Actor: d (−mean Q(s, tanh(pre)) + penalty·mean(pre²)), critic fixed.
            let (m_ref, m) = twins(Role::Actor, dims, &hyper.actor_hidden);
            c_ref.set_trainable(false);
            let pre_ref = m_ref.last_linear(&s, None, true, &hyper);
            let mut loss_ref = -c_ref
                .forward(&s, Some(&pre_ref.tanh()), false, &hyper)
                .mean(Kind::Float);
            if penalty != 0.0 {
                loss_ref += pre_ref.square().mean(Kind::Float) * penalty;
            }
            let g_ref = Net::gradients(&loss_ref, &[&m_ref]).unwrap().remove(0);
            let tape = m.taped(&s, None, true, &hyper);
            let act = tch::no_grad(|| tape.out.tanh());
            let critic = c.taped(&s, Some(&act), false, &hyper);
            let da = c.action_gradient(&critic, neg_mean_backward(&critic.out));
            let mut g_pre = Tensor::tanh_backward(&da, &act);
            if penalty != 0.0 {
                g_pre += penalty_backward(&tape.out, penalty);
            }
            let g = m.param_gradients(&tape, g_pre).unwrap();
            assert_same("actor gradient", &g_ref, &g);
        }
    }
}
