"""MCAP logs of episodes run in Python, in the layout ``shellflip compare`` reads."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from shellflip import _core
from shellflip.env import RecoveryEnv


class McapLog:
    """An ``eval``-style log of episodes (``shellflip compare`` and the offline
    scripts read it), written under ``<path>.partial`` and renamed by
    :meth:`finish` (or on leaving a ``with`` block without an exception).

    Args:
        path: the ``.mcap`` file to write.
        mjcf: the model the episodes ran on (attached to the log).
        controller: the run's name and topic prefix (e.g. ``sac``).
        seed: the run's seed, for the metadata.
        parameters: anything JSON describing the run (hyperparameters, ...).
    """

    def __init__(self, path: str | Path, mjcf: str | Path, controller: str, seed: int = 0,
                 parameters: Any = None):
        self.path = Path(path)
        try:
            text = json.dumps(parameters if parameters is not None else {}, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise _core.ShellflipError(f"parameters are not valid JSON: {e}") from None
        self._log = _core.Log(str(mjcf), str(self.path), controller, seed, text)

    def add(self, env) -> None:
        """Appends the episode ``env`` (a :class:`RecoveryEnv`, wrapped or not) just finished."""
        self._log.add(env.unwrapped._core)

    def __len__(self) -> int:
        return len(self._log)

    def finish(self) -> None:
        """Completes the file and gives it its final name."""
        self._log.finish()

    def __enter__(self) -> "McapLog":
        return self

    def abandon(self) -> None:
        """Gives the log up: its ``.partial`` file is removed, nothing is written."""
        self._log.abandon()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.finish()
        else:
            self.abandon()


def evaluate(policy: Callable[[np.ndarray], Any], mjcf: str | Path, *, episodes: int = 20,
             seed: int = 0, push: float | None = None, log: str | Path | None = None,
             controller: str = "python", parameters: Any = None,
             config: dict | None = None) -> list[dict]:
    """Runs ``policy`` (observation → action) over the episodes ``shellflip eval
    --seed SEED --episodes N [--push F]`` runs: episode ``i`` from
    :func:`shellflip.episode_seed` ``(seed, i)``, then with ``push`` the same
    seeds pushed. With ``log``, writes them as an MCAP log for ``compare``.

    Returns one dict per episode: ``episode``, ``seed``, ``push``, ``recovered``,
    ``recovered_since``, ``unstable``, ``steps``, ``return``.
    """
    if episodes < 1:
        raise _core.ShellflipError("episodes must be at least 1")
    env = RecoveryEnv(mjcf, config=config)
    out = McapLog(log, mjcf, controller, seed, parameters) if log is not None else None
    try:
        results = _run_episodes(policy, env, episodes, seed, push, out)
    except BaseException:
        if out is not None:
            out.abandon()
        raise
    if out is not None:
        out.finish()
    return results


def _run_episodes(policy, env, episodes, seed, push, out) -> list[dict]:
    """The episodes of :func:`evaluate`, each appended to ``out`` when given."""
    results = []
    pushes = [None] if push is None else [None, push]
    for p in pushes:
        for i in range(episodes):
            s = _core.episode_seed(seed, i)
            obs, _ = env.reset(seed=s, options={"push": p})
            ret, steps = 0.0, 0
            while True:
                obs, reward, terminated, truncated, info = env.step(policy(obs))
                ret += reward
                steps += 1
                if terminated or truncated:
                    break
            results.append({
                "episode": len(results), "seed": s, "push": p, "recovered": terminated,
                "recovered_since": info["recovered_since"], "unstable": info["unstable"],
                "steps": steps, "return": ret,
            })
            if out is not None:
                out.add(env)
    return results
