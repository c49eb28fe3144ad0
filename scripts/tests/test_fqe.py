"""fqe.py: Fitted Q Evaluation recovers values known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from synthlog import linear_episodes, write_log

import fqe
from shellflip_mcap import LogError, read_run

GAMMA = 0.9
K = -0.3


def policy(obs):
    """A linear policy a = k·x on the first observation field."""
    return K * obs[:, 0]


def exact_value(episodes):
    """V(x) = −p·x² for x' = 0.95x + 0.1a, r = −x² − 0.1a², a = kx: p = (1 + 0.1k²)/(1 − γ(0.95 + 0.1k)²)."""
    p = (1 + 0.1 * K * K) / (1 - GAMMA * (0.95 + 0.1 * K) ** 2)
    return float(np.mean([-p * e.observations()[0, 0] ** 2 for e in episodes]))


@pytest.mark.parametrize("noise", [0.0, 0.3], ids=["on-policy", "off-policy"])
def test_fqe_recovers_the_known_value(tmp_path, noise):
    logged = linear_episodes(30, 100, policy, GAMMA, noise=noise, seed=1)
    run = read_run(write_log(tmp_path / "lin.mcap", "lin", logged))
    cfg = fqe.FqeConfig(gamma=GAMMA, bootstrap=60)
    est = fqe.fqe(run.episodes, policy, cfg)
    exact = exact_value(run.episodes)
    assert est.ci_low <= exact <= est.ci_high
    assert abs(est.value - exact) < 0.01 * abs(exact)
    assert est.transitions == 30 * 99 and est.episodes == 30
    if noise == 0.0:
        # The logged policy evaluated against itself: its Monte-Carlo return (γ¹⁰⁰ ≈ 3e-5 left out).
        mc = np.mean([fqe.discounted_return(e, GAMMA) for e in run.episodes])
        assert est.ci_low <= mc <= est.ci_high
        assert abs(est.value - mc) < 0.01 * abs(mc)


def test_recovered_episodes_are_terminal(tmp_path):
    """One step to a terminal bonus: Q(s₀) = r₀ + γ·r₁ exactly, nothing after
    (θ = 0 marks the first step, θ = 1 the terminal one, so a linear Q is exact)."""
    from synthlog import SynthEpisode

    eps = []
    for i in range(20):
        obs = np.zeros((2, 7))
        obs[:, 0] = 0.1 * i
        obs[:, 2] = [0.0, 1.0]
        eps.append(SynthEpisode(seed=i, obs=obs, action=np.zeros(2), reward=np.array([-1.0, 20.0]),
                                end="recovered", since=0.0))
    run = read_run(write_log(tmp_path / "term.mcap", "t", eps))
    est = fqe.fqe(run.episodes, lambda o: np.zeros(len(o)), fqe.FqeConfig(gamma=GAMMA, rff=0, ridge=1e-9, bootstrap=20))
    assert est.value == pytest.approx(-1.0 + GAMMA * 20.0, abs=1e-4)


def test_a_policy_whose_value_diverges_is_refused(tmp_path):
    """a = 5x makes x' = 1.45x: the value is −∞, and FQE says it cannot estimate it."""
    logged = linear_episodes(20, 100, policy, GAMMA, noise=0.3, seed=2)
    run = read_run(write_log(tmp_path / "lin.mcap", "lin", logged))
    with pytest.raises(LogError, match="FQE diverges on these logs"):
        fqe.fqe(run.episodes, lambda o: 5.0 * o[:, 0], fqe.FqeConfig(gamma=GAMMA, bootstrap=10))
