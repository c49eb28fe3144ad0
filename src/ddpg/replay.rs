//! The replay buffer and the n-step transitions that go into it.

use super::hyper::Hyper;
use super::layout::Dims;
use super::tensors::Tensors;
use crate::error::{Error, ErrorKind, Result};
use crate::rng::Rng;

/// The replay buffer: a ring of transitions in arrays allocated once. A
/// transition is (s_t, a_t, R, s_{t+m}, done, γᵐ): with n-step returns
/// ([`Hyper::n_step`]) R = Σ_{k<m} γᵏ·r_{t+k} is the discounted reward of m
/// steps and s_{t+m} the state to bootstrap from (m = 1: one-step DDPG).
pub struct Replay {
    capacity: usize,
    dims: Dims,
    len: usize,
    next: usize,
    rows: Columns,
    /// 1 where the transition ended in a recovery (no bootstrapping past it).
    done: Vec<f32>,
    /// γᵐ: the discount of the bootstrapped value, m the transition's steps.
    discount: Vec<f32>,
}

impl Replay {
    /// An empty buffer of `capacity` transitions of sizes `dims`.
    pub fn new(capacity: usize, dims: Dims) -> Replay {
        Replay {
            capacity,
            dims,
            len: 0,
            next: 0,
            rows: Columns::new(capacity, dims),
            done: vec![0.0; capacity],
            discount: vec![0.0; capacity],
        }
    }

    /// Adds the stored transitions to `out` (`replay.obs`, `replay.act`
    /// — shape `[n]` with one action, `[n, actions]` with more —, `replay.rew`,
    /// `replay.next_obs`, `replay.done`, and `replay.discount` unless every
    /// discount is γ, with one-step returns `h`); returns the ring's cursor,
    /// the one number that is not a tensor.
    pub fn save_into(&self, h: &Hyper, out: &mut Tensors) -> usize {
        let (f, na) = (self.dims.features, self.dims.actions);
        let (n, d) = (self.len as i64, f as i64);
        let rows = |v: &[f32], w: usize| v[..self.len * w].to_vec();
        let c = &self.rows;
        out.push("replay.obs".into(), vec![n, d], rows(&c.obs, f));
        out.push("replay.act".into(), act_shape(n, na), rows(&c.act, na));
        out.push("replay.rew".into(), vec![n], rows(&c.rew, 1));
        out.push("replay.next_obs".into(), vec![n, d], rows(&c.next_obs, f));
        out.push("replay.done".into(), vec![n], rows(&self.done, 1));
        if h.n_step > 1 {
            // With one-step returns every discount is γ: not stored.
            out.push("replay.discount".into(), vec![n], rows(&self.discount, 1));
        }
        self.next
    }

    /// The buffer of hyperparameters `h` and sizes `dims` saved by
    /// [`Replay::save_into`], its cursor at `next`.
    pub fn load_from(src: &Tensors, h: &Hyper, dims: Dims, next: usize) -> Result<Replay> {
        let mut rp = Replay::new(h.buffer_size, dims);
        let n = src.shape("replay.act")?.first().copied().unwrap_or(-1);
        if n < 0 || n as usize > rp.capacity || next >= rp.capacity {
            return Err(Error::of_kind(
                ErrorKind::CorruptCheckpoint,
                "replay buffer does not fit the hyperparameters' buffer_size",
            ));
        }
        rp.len = n as usize;
        rp.next = next;
        let d = dims.features as i64;
        let fill = |name: &str, shape: &[i64], dst: &mut Vec<f32>| -> Result<()> {
            let data = src.data(name, shape)?;
            dst[..data.len()].copy_from_slice(data);
            Ok(())
        };
        fill("replay.obs", &[n, d], &mut rp.rows.obs)?;
        fill("replay.act", &act_shape(n, dims.actions), &mut rp.rows.act)?;
        fill("replay.rew", &[n], &mut rp.rows.rew)?;
        fill("replay.next_obs", &[n, d], &mut rp.rows.next_obs)?;
        fill("replay.done", &[n], &mut rp.done)?;
        if h.n_step > 1 {
            fill("replay.discount", &[n], &mut rp.discount)?;
        } else {
            rp.discount.fill(h.gamma as f32);
        }
        Ok(rp)
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores one transition, overwriting the oldest when full: return `r`
    /// of the steps from `s`, then `s2` and `done` where they ended, `discount`
    /// = γᵐ for m steps.
    pub fn push(&mut self, s: &[f32], a: &[f32], r: f32, s2: &[f32], done: bool, discount: f32) {
        let i = self.next;
        self.rows.set(i, s, a, r, s2);
        self.done[i] = f32::from(u8::from(done));
        self.discount[i] = discount;
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Fills `b` with a uniform sample (with replacement) drawn from `rng`.
    pub(super) fn sample(&self, rng: &mut Rng, b: &mut Minibatch) {
        for k in 0..b.boot.len() {
            let i = rng.below(self.len);
            b.rows.copy_row(k, &self.rows, i);
            b.boot[k] = (1.0 - self.done[i]) * self.discount[i];
        }
    }
}

/// The steps of the current episode whose n-step transitions still wait for
/// later rewards: (s, a, r) of at most [`Hyper::n_step`] steps, oldest first.
/// Always empty between episodes (so never in a checkpoint).
pub type Window = std::collections::VecDeque<Transition>;

/// One step as the window holds it: the features, the action(s), the reward.
pub type Transition = (Vec<f32>, Vec<f32>, f64);

/// The shape of `replay.act` for `n` transitions of `actions` actions: [n]
/// for one (as every checkpoint of the 1-D mode has it), else [n, actions].
fn act_shape(n: i64, actions: usize) -> Vec<i64> {
    if actions == 1 {
        vec![n]
    } else {
        vec![n, actions as i64]
    }
}

/// Moves the oldest step of `window` into `replay` as an n-step transition
/// over every step in the window: return Σ γᵏ·r_k, bootstrapped (unless
/// `done`) from `s_end`, the state after the window's last step, with γᵐ.
fn store_oldest(replay: &mut Replay, window: &mut Window, gamma: f64, s_end: &[f32], done: bool) {
    let m = window.len();
    // Horner from the last reward back, so a one-step window stores r itself.
    let ret = window
        .iter()
        .rev()
        .skip(1)
        .fold(window[m - 1].2, |acc, step| step.2 + gamma * acc);
    if let Some((s, a, _)) = window.pop_front() {
        replay.push(&s, &a, ret as f32, s_end, done, gamma.powi(m as i32) as f32);
    }
}

/// How an episode stands after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum End {
    /// It goes on.
    Running,
    /// It recovered: no bootstrapping past it (its bonus is the last reward).
    Terminated,
    /// It hit the time limit (or physics went unstable): the value of the
    /// state it stopped in is bootstrapped.
    Truncated,
}

/// Adds the step `step` = (s, a, r) that led to `s2` to `window` and moves
/// into `replay` every n-step transition it completes: the oldest step's once
/// the window holds `n_step` steps, every pending one when the episode ends
/// here (`end`). `step` is `None` for an unstable step, which is not data:
/// the episode ends at `s2`, the state before it.
pub fn record_step(
    replay: &mut Replay,
    window: &mut Window,
    h: &Hyper,
    step: Option<Transition>,
    s2: &[f32],
    end: End,
) {
    window.extend(step);
    if end != End::Running {
        while !window.is_empty() {
            store_oldest(replay, window, h.gamma, s2, end == End::Terminated);
        }
    } else if window.len() as u64 >= h.n_step {
        store_oldest(replay, window, h.gamma, s2, false);
    }
}

/// Transitions column by column (row i of each column is transition i):
/// states, actions, returns and the states they end in, as the replay buffer
/// keeps them and a minibatch hands them to the update.
pub(super) struct Columns {
    dims: Dims,
    pub(super) obs: Vec<f32>,
    pub(super) act: Vec<f32>,
    pub(super) rew: Vec<f32>,
    pub(super) next_obs: Vec<f32>,
}

impl Columns {
    /// `n` rows of zeros, of sizes `dims`.
    fn new(n: usize, dims: Dims) -> Columns {
        Columns {
            dims,
            obs: vec![0.0; n * dims.features],
            act: vec![0.0; n * dims.actions],
            rew: vec![0.0; n],
            next_obs: vec![0.0; n * dims.features],
        }
    }

    /// Row `i` becomes (`s`, `a`, `r`, `s2`).
    fn set(&mut self, i: usize, s: &[f32], a: &[f32], r: f32, s2: &[f32]) {
        let (f, na) = (self.dims.features, self.dims.actions);
        self.obs[i * f..(i + 1) * f].copy_from_slice(s);
        self.next_obs[i * f..(i + 1) * f].copy_from_slice(s2);
        self.act[i * na..(i + 1) * na].copy_from_slice(a);
        self.rew[i] = r;
    }

    /// Row `k` becomes row `i` of `src`.
    fn copy_row(&mut self, k: usize, src: &Columns, i: usize) {
        let (f, na) = (self.dims.features, self.dims.actions);
        let states = i * f..(i + 1) * f;
        let (s, s2) = (&src.obs[states.clone()], &src.next_obs[states]);
        self.set(k, s, &src.act[i * na..(i + 1) * na], src.rew[i], s2);
    }
}

/// One minibatch, in buffers allocated once.
pub(super) struct Minibatch {
    pub(super) rows: Columns,
    /// γᵐ·(1 − done): the weight of Q′ at the transition's end in the target.
    pub(super) boot: Vec<f32>,
    /// The clipped target-policy noise of each row and action (TD3's smoothing).
    pub(super) target_noise: Vec<f32>,
}

impl Minibatch {
    /// A minibatch of `n` rows of sizes `dims`.
    pub(super) fn new(n: usize, dims: Dims) -> Minibatch {
        Minibatch {
            rows: Columns::new(n, dims),
            boot: vec![0.0; n],
            target_noise: vec![0.0; n * dims.actions],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ddpg::features::FEAT_DIM;

    /// State k of the hand-made episodes: every feature k.
    fn state(k: usize) -> Vec<f32> {
        vec![k as f32; FEAT_DIM]
    }

    /// Plays rewards 1, 2, 4, … (step k from state k to k + 1, action k/10)
    /// into a fresh buffer with `n_step` and γ = 0.5 (exact in f32); the last
    /// of `steps` steps ends the episode with `end` (`None`: the step after
    /// it is unstable). Returns each stored transition as (first state's
    /// feature, action, return, last state's feature, done, discount, boot).
    fn play(
        n_step: u64,
        steps: usize,
        end: Option<End>,
    ) -> Vec<(f32, f32, f32, f32, f32, f32, f32)> {
        let h = Hyper {
            n_step,
            gamma: 0.5,
            ..Hyper::default()
        };
        let mut replay = Replay::new(16, Dims::SWING);
        let mut window = Window::new();
        for k in 0..steps {
            let last = k + 1 == steps;
            let step_end = match (last, end) {
                (true, Some(e)) => e,
                _ => End::Running,
            };
            let r = f64::from(1u32 << k);
            let step = (state(k), vec![k as f32 / 10.0], r);
            record_step(
                &mut replay,
                &mut window,
                &h,
                Some(step),
                &state(k + 1),
                step_end,
            );
        }
        if end.is_none() {
            record_step(
                &mut replay,
                &mut window,
                &h,
                None,
                &state(steps),
                End::Truncated,
            );
        }
        assert!(window.is_empty(), "an episode's end leaves nothing pending");
        let mut batch = Minibatch::new(1, Dims::SWING);
        (0..replay.len())
            .map(|i| {
                // What the update sees of transition i: a one-row minibatch.
                let mut one = Replay::new(1, Dims::SWING);
                let mut s = [0.0; FEAT_DIM];
                s.copy_from_slice(&replay.rows.obs[i * FEAT_DIM..(i + 1) * FEAT_DIM]);
                let mut s2 = [0.0; FEAT_DIM];
                s2.copy_from_slice(&replay.rows.next_obs[i * FEAT_DIM..(i + 1) * FEAT_DIM]);
                let done = replay.done[i] == 1.0;
                one.push(
                    &s,
                    &[replay.rows.act[i]],
                    replay.rows.rew[i],
                    &s2,
                    done,
                    replay.discount[i],
                );
                one.sample(&mut Rng::new(0), &mut batch);
                assert_eq!((batch.rows.obs[0], batch.rows.next_obs[0]), (s[0], s2[0]));
                let row = (s[0], replay.rows.act[i], replay.rows.rew[i], s2[0]);
                (
                    row.0,
                    row.1,
                    row.2,
                    row.3,
                    replay.done[i],
                    replay.discount[i],
                    batch.boot[0],
                )
            })
            .collect()
    }

    #[test]
    fn n_step_transitions_have_the_known_returns_discounts_and_ends() {
        // Five steps (rewards 1, 2, 4, 8, 16), N = 3, recovered on the last:
        // full windows first, then the shorter ones inside the episode's end,
        // which do not bootstrap (boot 0).
        let recovered = play(3, 5, Some(End::Terminated));
        let expected = vec![
            (
                0.0,
                0.0,
                1.0 + 0.5 * 2.0 + 0.25 * 4.0,
                3.0,
                0.0,
                0.125,
                0.125,
            ),
            (
                1.0,
                0.1,
                2.0 + 0.5 * 4.0 + 0.25 * 8.0,
                4.0,
                0.0,
                0.125,
                0.125,
            ),
            (
                2.0,
                0.2,
                4.0 + 0.5 * 8.0 + 0.25 * 16.0,
                5.0,
                1.0,
                0.125,
                0.0,
            ),
            (3.0, 0.3, 8.0 + 0.5 * 16.0, 5.0, 1.0, 0.25, 0.0),
            (4.0, 0.4, 16.0, 5.0, 1.0, 0.5, 0.0),
        ];
        assert_eq!(recovered, expected);
        // The same at the time limit: the short windows bootstrap from the
        // last state with γᵐ of their own length.
        let truncated = play(3, 5, Some(End::Truncated));
        let mut bootstrapped = expected.clone();
        for t in &mut bootstrapped[2..] {
            (t.4, t.6) = (0.0, t.5);
        }
        assert_eq!(truncated, bootstrapped);
        // An unstable step after two: neither is a full window; both
        // bootstrap from the last stable state, 2.
        assert_eq!(
            play(3, 2, None),
            vec![
                (0.0, 0.0, 1.0 + 0.5 * 2.0, 2.0, 0.0, 0.25, 0.25),
                (1.0, 0.1, 2.0, 2.0, 0.0, 0.5, 0.5),
            ]
        );
        // N = 1 is one-step DDPG: every step stored as it happens, with γ.
        assert_eq!(
            play(1, 3, Some(End::Terminated)),
            vec![
                (0.0, 0.0, 1.0, 1.0, 0.0, 0.5, 0.5),
                (1.0, 0.1, 2.0, 2.0, 0.0, 0.5, 0.5),
                (2.0, 0.2, 4.0, 3.0, 1.0, 0.5, 0.0),
            ]
        );
        // A window longer than the episode: every transition is a short one.
        assert_eq!(
            play(10, 2, Some(End::Truncated)),
            vec![
                (0.0, 0.0, 1.0 + 0.5 * 2.0, 2.0, 0.0, 0.25, 0.25),
                (1.0, 0.1, 2.0, 2.0, 0.0, 0.5, 0.5),
            ]
        );
    }
}

#[cfg(test)]
mod wrap_around {
    use super::*;
    use crate::ddpg::features::FEAT_DIM;

    #[test]
    fn a_full_buffer_overwrites_its_oldest_transitions() {
        let mut replay = Replay::new(3, Dims::SWING);
        for k in 0..5 {
            let f = k as f32;
            replay.push(
                &[f; FEAT_DIM],
                &[f],
                10.0 * f,
                &[f + 1.0; FEAT_DIM],
                k == 4,
                0.5,
            );
        }
        assert_eq!((replay.len(), replay.next), (3, 2));
        let mut batch = Minibatch::new(200, Dims::SWING);
        replay.sample(&mut Rng::new(1), &mut batch);
        let mut seen = [false; 5];
        for i in 0..200 {
            let a = batch.rows.act[i];
            seen[a as usize] = true;
            // Each sampled row is one transition, all of its fields together.
            assert_eq!(batch.rows.rew[i], 10.0 * a);
            assert!(batch.rows.obs[i * FEAT_DIM..(i + 1) * FEAT_DIM]
                .iter()
                .all(|&x| x == a));
            assert!(batch.rows.next_obs[i * FEAT_DIM..(i + 1) * FEAT_DIM]
                .iter()
                .all(|&x| x == a + 1.0));
            assert_eq!(batch.boot[i], if a == 4.0 { 0.0 } else { 0.5 });
        }
        // Transitions 0 and 1 were overwritten by 3 and 4; 2, 3 and 4 remain.
        assert_eq!(seen, [false, false, true, true, true]);
    }
}
