"""Fitted Q Evaluation with a linear function approximator, in numpy.

Estimates the discounted value of a deterministic policy π from transitions
logged by any controller. Q(s, a) = φ(s, a)·w with φ a fixed feature map
(constant, linear and quadratic terms plus random Fourier features of the
standardized inputs); each FQE iteration is a ridge regression onto the
targets r + γ·(1 − done)·Q(s', π(s')). Linear FQE off-policy can diverge (the
"deadly triad"); the update's spectral radius tells beforehand, and a
diverging fit is refused rather than reported. Because φ is fixed, the regression's
normal equations are sums over episodes, so bootstrap resamples of episodes
cost one small solve each and are iterated together.

The value reported is the mean of Q(s₀, π(s₀)) over the episodes' start states.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from shellflip_mcap import Episode, LogError  # first: it sets numpy's thread count

# isort: split
import numpy as np

#: A deterministic policy: observations (n, 7) → actions (n,).
Policy = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class FqeConfig:
    """How the Q function is fitted and how its uncertainty is estimated."""

    #: Discount factor of the value being estimated.
    gamma: float = 0.995
    #: Number of random Fourier features (0: polynomial features only).
    rff: int = 64
    #: Bandwidth of the random Fourier features, in standard deviations of the inputs.
    rff_scale: float = 1.0
    #: Ridge penalty per transition (the penalty is this × number of transitions).
    ridge: float = 1e-4
    #: Most FQE iterations; it stops earlier when the weights have converged.
    max_iter: int = 1 << 20
    #: Convergence: the change of every weight, relative to the largest weight.
    tol: float = 1e-9
    #: Bootstrap resamples of the episodes for the confidence interval.
    bootstrap: int = 100
    #: Two-sided confidence level of the interval.
    level: float = 0.95
    #: Seed of the random features and the bootstrap.
    seed: int = 0


@dataclass
class Transitions:
    """One episode's transitions (s, a, r, s', done), observations as (n, 7) arrays."""

    s: np.ndarray
    a: np.ndarray
    r: np.ndarray
    s_next: np.ndarray
    done: np.ndarray
    #: The episode's first observation (its start state).
    s0: np.ndarray


def transitions(ep: Episode) -> Transitions | None:
    """The episode's transitions from consecutive logged steps.

    Step i's observation, action and reward, with step i+1's observation as s'.
    A recovered episode's last step is terminal (done, s' unused); a truncated
    episode's last step has no logged s' and is dropped, so the step before it
    bootstraps as through any time limit. None for an unstable episode, which
    is never used as data (docs/task.md), or one too short to give a transition.
    """
    if ep.unstable:
        return None
    obs = ep.observations()
    a, r = ep.states["action"], ep.states["reward"]
    n = len(obs)
    if ep.end == "recovered":
        s_next = np.vstack([obs[1:], obs[-1:]])
        done = np.zeros(n, dtype=bool)
        done[-1] = True
        keep = n
    else:
        s_next, done, keep = obs[1:], np.zeros(n - 1, dtype=bool), n - 1
    if keep == 0:
        return None
    return Transitions(obs[:keep], a[:keep], r[:keep], s_next, done, obs[0])


def inputs(obs: np.ndarray, a: np.ndarray) -> np.ndarray:
    """What the features see: the observation with the roll φ as (sin φ, cos φ)
    (φ jumps from +π to −π at upright), and the action."""
    x, x_dot, theta, theta_dot, phi, phi_dot, force = obs.T
    return np.column_stack([x, x_dot, theta, theta_dot, np.sin(phi), np.cos(phi), phi_dot, force, a])


class Features:
    """The fixed feature map φ(s, a): 1, z, the products zᵢzⱼ (i ≤ j) and
    √(2/m)·cos(Wz + b), with z the inputs standardized by the logged data."""

    def __init__(self, sample: np.ndarray, cfg: FqeConfig, rng: np.random.Generator):
        self.mean = sample.mean(axis=0)
        std = sample.std(axis=0)
        self.std = np.where(std > 1e-12, std, 1.0)
        d = sample.shape[1]
        self.pairs = np.triu_indices(d)
        self.w = rng.normal(0.0, 1.0 / cfg.rff_scale, size=(d, cfg.rff))
        self.b = rng.uniform(0.0, 2 * np.pi, size=cfg.rff)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        z = (z - self.mean) / self.std
        quad = z[:, self.pairs[0]] * z[:, self.pairs[1]]
        rff = np.sqrt(2.0 / max(self.b.size, 1)) * np.cos(z @ self.w + self.b)
        return np.column_stack([np.ones(len(z)), z, quad, rff])


@dataclass
class FqeResult:
    """The estimate and its bootstrap interval."""

    #: Mean of Q(s₀, π(s₀)) over the logged start states, fitted on all episodes.
    value: float
    #: Bootstrap percentile interval (resampling episodes) at ``cfg.level``.
    ci_low: float
    ci_high: float
    #: Episodes and transitions used.
    episodes: int
    transitions: int
    #: FQE iterations until convergence (full data).
    iterations: int
    #: Spectral radius of the FQE update on the full data (< 1: it converges).
    spectral_radius: float
    #: Bootstrap resamples left out because FQE would diverge on them.
    bootstrap_left_out: int


def _operators(a: np.ndarray, b: np.ndarray, c: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """The FQE update w ← v + M·w as (v, M), batched over a leading axis.

    One FQE iteration is the ridge regression w ← (ΦᵀΦ + λD)⁻¹ Φᵀ(r + γ(1−done)Φ'w);
    with ``a`` = ΦᵀΦ + λD, ``b`` = Φᵀr and ``c`` = Φᵀ(1−done)Φ' that is
    v = a⁻¹b and M = γ·a⁻¹c. The iterations converge iff M's spectral radius is < 1.
    """
    solved = np.linalg.solve(a, np.concatenate([b[:, :, None], c], axis=2))
    return solved[:, :, 0], gamma * solved[:, :, 1:]


def _iterate(v: np.ndarray, m: np.ndarray, cfg: FqeConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The FQE iterates w_k = Σ_{i<k} Mⁱ·v (k updates w ← v + M·w from w = 0), by
    repeated squaring: w ← w + S·w, S ← S², so k = 2, 4, 8, …

    Each batch entry stops when none of its weights changes by more than
    ``cfg.tol`` of its largest. Returns the weights, the iterations each took,
    and which converged (an entry whose update has spectral radius ≥ 1 overflows
    or never settles, and is marked False).
    """
    w, s, k = v, m, 1
    iterations = np.zeros(len(v), dtype=np.int64)
    with np.errstate(over="ignore", invalid="ignore"):
        while k < cfg.max_iter and not np.all(iterations):
            nxt = w + (s @ w[:, :, None])[:, :, 0]
            k *= 2
            change = np.max(np.abs(nxt - w), axis=1) / np.maximum(np.max(np.abs(nxt), axis=1), 1e-12)
            running = iterations == 0
            w = np.where(running[:, None], nxt, w)
            iterations[running & (change < cfg.tol)] = k
            s = s @ s
    return w, iterations, (iterations > 0) & np.all(np.isfinite(w), axis=1)


def fqe(episodes: list[Episode], policy: Policy, cfg: FqeConfig = FqeConfig()) -> FqeResult:
    """Fitted Q Evaluation of ``policy`` on the logged ``episodes`` (see the module's docstring).

    Refuses (:class:`LogError`) when the iterations would diverge on the data,
    which happens when the policy leads where the logs do not go; bootstrap
    resamples on which they would diverge are left out and counted.
    """
    data = [t for t in map(transitions, episodes) if t is not None]
    if not data:
        raise LogError("no usable transitions for FQE (every episode unstable or empty)")
    rng = np.random.default_rng(cfg.seed)
    all_s = np.vstack([t.s for t in data])
    feats = Features(inputs(all_s, np.concatenate([t.a for t in data])), cfg, rng)
    m = 1 + 9 + len(feats.pairs[0]) + cfg.rff
    gram = np.empty((len(data), m, m))
    cross = np.empty((len(data), m, m))
    rhs = np.empty((len(data), m))
    start = np.empty((len(data), m))
    for i, t in enumerate(data):
        phi = feats(inputs(t.s, t.a))
        phi_next = feats(inputs(t.s_next, policy(t.s_next))) * (~t.done)[:, None]
        gram[i], cross[i], rhs[i] = phi.T @ phi, phi.T @ phi_next, phi.T @ t.r
        start[i] = feats(inputs(t.s0[None, :], policy(t.s0[None, :])))[0]
    # The ridge penalty spares the constant feature: shrinking it would shrink
    # every value towards 0, as a shorter horizon would.
    penalty = np.eye(m)
    penalty[0, 0] = 0.0
    lengths = np.array([len(t.r) for t in data], dtype=float)

    def operators(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`_operators` for each row of episode counts (a bootstrap resample or all ones)."""
        a = (counts @ gram.reshape(len(data), -1)).reshape(-1, m, m)
        a += (cfg.ridge * (counts @ lengths))[:, None, None] * penalty
        c = (counts @ cross.reshape(len(data), -1)).reshape(-1, m, m)
        return _operators(a, counts @ rhs, c, cfg.gamma)

    def value(w: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """Mean start-state value for each (weights, counts) pair."""
        return np.einsum("ke,ke->k", counts, w @ start.T) / counts.sum(axis=1)

    ones = np.ones((1, len(data)))
    v, mat = operators(ones)
    radius = float(np.max(np.abs(np.linalg.eigvals(mat[0]))))
    if radius >= 1.0:
        raise LogError(
            f"FQE diverges on these logs (spectral radius {radius:.3f} ≥ 1): the policy leads where "
            "the logs do not go; add rollouts of the policy itself (eval --log) or raise --ridge"
        )
    w, iterations, ok = _iterate(v, mat, cfg)
    if not ok[0]:
        raise LogError(f"FQE did not converge in {cfg.max_iter} iterations (try a larger --ridge)")
    estimate = float(value(w, ones)[0])
    counts = rng.multinomial(len(data), np.full(len(data), 1.0 / len(data)), size=cfg.bootstrap).astype(float)
    w, _, stable = _iterate(*operators(counts), cfg)
    if stable.sum() < max(2, cfg.bootstrap // 2):
        raise LogError(f"FQE diverges on {np.sum(~stable)} of {cfg.bootstrap} bootstrap resamples: "
                       "too little data near the policy's path for an interval")
    boot = value(w[stable], counts[stable])
    alpha = (1.0 - cfg.level) / 2.0
    low, high = np.quantile(boot, [alpha, 1.0 - alpha])
    return FqeResult(
        value=estimate,
        ci_low=float(low),
        ci_high=float(high),
        episodes=len(data),
        transitions=int(lengths.sum()),
        iterations=int(iterations[0]),
        spectral_radius=radius,
        bootstrap_left_out=int(np.sum(~stable)),
    )


def discounted_return(ep: Episode, gamma: float) -> float:
    """Σₜ γᵗ rₜ over the logged steps of the episode."""
    r = ep.states["reward"]
    return float(np.sum(r * gamma ** np.arange(len(r))))
