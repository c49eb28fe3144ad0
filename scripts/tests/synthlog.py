"""Writes small MCAP files in shellflip's layout from made-up episodes, for tests
that need a known answer or a damaged file (the Rust program writes the real ones)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer

from shellflip import OBS_FIELDS as FIELDS


@dataclass
class SynthEpisode:
    """A made-up episode: per-step observations (n, 7), actions, rewards and its end."""

    seed: int
    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    #: "recovered", "truncated" or "unstable".
    end: str
    #: Start of the recovered hold window (s), for recovered episodes.
    since: float | None = None
    push: dict | None = None
    dt: float = 0.02


def write_log(path: Path, controller: str, episodes: list[SynthEpisode], edge_angle: float = 1.0,
              metadata: bool = True, push_tolerance_n: float | None = None) -> Path:
    """Writes ``episodes`` as ``shellflip eval --log`` would (states, events, metadata)."""
    with path.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, chunk_size=4096)
        w.start()
        state_schema = w.register_schema("shellflip.State", "jsonschema", b"{}")
        event_schema = w.register_schema("shellflip.Event", "jsonschema", b"{}")
        state = w.register_channel(f"/{controller}/state", "json", state_schema)
        event = w.register_channel(f"/{controller}/event", "json", event_schema)
        if metadata:
            w.add_metadata("shellflip", {
                "controller": controller, "seed": "0", "model_sha256": "0" * 64,
                "program_version": "test", "mujoco_version": "2.2.2",
                "edge_angle": repr(edge_angle), "parameters": "{}",
            })

        def put(channel: int, i: int, t: float, msg: dict) -> None:
            ns = int(round((i * 20.0 + t) * 1e9))
            w.add_message(channel, log_time=ns, data=json.dumps(msg).encode(), publish_time=ns)

        for i, ep in enumerate(episodes):
            start = {"t": 0.0, "episode": i, "kind": "episode_start", "seed": str(ep.seed)}
            if ep.push is not None:
                start["push"] = ep.push
            put(event, i, 0.0, start)
            for k in range(len(ep.obs)):
                t = k * ep.dt
                row = {"t": t, **dict(zip(FIELDS, map(float, ep.obs[k]))), "action": float(ep.action[k]),
                       "reward": float(ep.reward[k]), "episode": i}
                put(state, i, t, row)
            t_end = len(ep.obs) * ep.dt
            end = {"t": t_end, "episode": i, "kind": ep.end}
            if ep.end == "recovered":
                end["since"] = ep.since
            if ep.end == "unstable":
                end["detail"] = "non-finite state"
            put(event, i, t_end, end)
        if metadata:
            tolerance = "null" if push_tolerance_n is None else repr(push_tolerance_n)
            w.add_metadata("shellflip.summary", {"push_tolerance_n": tolerance})
        w.finish()
    return path


def linear_episodes(n_episodes: int, steps: int, policy, gamma: float, noise: float = 0.0, seed: int = 0):
    """Episodes of a linear system with a quadratic reward, whose value is known.

    x' = 0.95·x + 0.1·a, r = −x² − 0.1·a² (x is the observation's first field,
    the others are 0), actions from ``policy`` plus Gaussian ``noise``; truncated
    after ``steps`` steps. Returns the episodes and, for a linear policy a = k·x,
    the exact value coefficient p in V(x) = −p·x² (``None`` is never returned;
    ``policy`` must be linear for it to be exact).
    """
    rng = np.random.default_rng(seed)
    out = []
    for e in range(n_episodes):
        x = rng.uniform(-1.0, 1.0)
        obs = np.zeros((steps, 7))
        act = np.zeros(steps)
        rew = np.zeros(steps)
        for k in range(steps):
            obs[k, 0] = x
            a = float(policy(obs[k:k + 1])[0]) + noise * rng.normal()
            act[k], rew[k] = a, -x * x - 0.1 * a * a
            x = 0.95 * x + 0.1 * a
        out.append(SynthEpisode(seed=e, obs=obs, action=act, reward=rew, end="truncated"))
    return out
