"""``RecoveryEnv``: the Gymnasium face of the Rust recovery environment."""

from __future__ import annotations

import json
import numbers
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from shellflip import _core

#: The observation's entries in order: the paper's state S plus the contact force.
OBS_FIELDS = _core.OBS_FIELDS

#: The joints mode's added observation entries, after :data:`OBS_FIELDS`: joint
#: angles and velocities, gravity in the body frame, the gyro, foot contacts,
#: the previous action (``docs/task.md``).
PROPRIO_FIELDS = _core.PROPRIO_FIELDS

#: Action modes: ``swing`` (the paper's one number, every hip together, knees
#: straight) and ``joints`` (eight servo targets, :data:`JOINT_NAMES` order).
ACTION_MODES = _core.ACTION_MODES

#: The joints mode's motors, in action order.
JOINT_NAMES = _core.JOINT_NAMES

#: Task variants: ``recover`` (lying inverted, no push unless ``push`` is given),
#: ``push`` (the same with the standard push, 10 N for 0.2 s from 1.0 s,
#: the one behind Table 2's push adjustment time) and ``randomized`` (random
#: falls, body, ground, sensor noise and latency, every draw from the reset's
#: seed; the ranges are the env config's ``randomization``, ``docs/task.md``) and
#: ``terrain`` (the randomized task on ground drawn per episode: rough ground,
#: stones, stairs, slopes; the env config's ``terrain``, ``docs/task.md``).
TASKS = ("recover", "push", "randomized", "terrain")

#: The standard push of ``shellflip eval --push`` (a copy of the Rust side's).
STANDARD_PUSH = dict(_core.STANDARD_PUSH)


def _push(value: Any) -> dict | None:
    """A push option as the env config's push object (or None for no push).

    Accepts None, a force in newtons (standard start and duration), or a dict
    with ``force_n`` and optionally ``start_s`` and ``duration_s``.
    """
    if value is None:
        return None
    if isinstance(value, bool):
        raise _core.ShellflipError(f"push must be a force in N or a dict, got {value!r}")
    if isinstance(value, (int, float)):
        return {**STANDARD_PUSH, "force_n": _number("push force_n", value)}
    if isinstance(value, dict):
        unknown = set(value) - set(STANDARD_PUSH)
        if unknown or "force_n" not in value:
            raise _core.ShellflipError(
                f"push needs force_n (and optionally start_s, duration_s), got keys {sorted(value)}"
            )
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise _core.ShellflipError(f"push {k} must be a number, got {v!r}")
        return {**STANDARD_PUSH, **{k: _number(f"push {k}", v) for k, v in value.items()}}
    raise _core.ShellflipError(f"push must be a force in N or a dict, got {value!r}")


def _number(what: str, value: Any) -> float:
    """``value`` as a float for the Rust side (whose one validation bounds it), or
    a ``ShellflipError`` for what is no number at all."""
    try:
        return float(value)
    except OverflowError:
        raise _core.ShellflipError(f"{what} is too large for a number, got {value!r}") from None


class RecoveryEnv(gymnasium.Env):
    """The recovery task: the robot lies on its shell and must end up standing.

    Args:
        mjcf: the robot's MJCF file (``mjcf/robot.xml``).
        task: a variant from :data:`TASKS`.
        push: the push of every episode (see :func:`_push`); overrides the task's.
        config: overrides of the env config (``docs/python.md``), e.g.
            ``{"time_limit_s": 10, "reward": {"recovery_bonus": 50}}``.
        action: an action mode from :data:`ACTION_MODES`.

    Observation: float64 ``(7,)`` in :data:`OBS_FIELDS` order (``(41,)`` with
    ``action="joints"``: then :data:`PROPRIO_FIELDS`). Action: float64 ``(1,)``
    in [-1, 1], all four hip servo targets (``(8,)`` with ``action="joints"``:
    one servo target per motor, :data:`JOINT_NAMES` order). ``terminated``: recovered;
    ``truncated``: time limit or unstable physics. ``info`` holds ``t``,
    ``recovered``, ``recovered_since``, ``unstable``, ``pushing``,
    ``feet_down`` and the state by name.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        mjcf: str | Path = "mjcf/robot.xml",
        *,
        task: str = "recover",
        push: Any = None,
        config: dict | None = None,
        action: str = "swing",
        render_mode: str | None = None,
    ):
        if task not in TASKS:
            raise _core.ShellflipError(f"unknown task '{task}' (one of {', '.join(TASKS)})")
        if action not in ACTION_MODES:
            raise _core.ShellflipError(
                f"unknown action mode {action!r} (one of {', '.join(ACTION_MODES)})"
            )
        if render_mode is not None:
            raise _core.ShellflipError(f"render_mode {render_mode!r} is not supported (none is)")
        cfg = dict(config or {})
        if action != "swing":
            cfg["action"] = action
        if push is not None:
            cfg["push"] = _push(push)
        elif task == "push":
            cfg["push"] = dict(STANDARD_PUSH)
        if task == "randomized" and cfg.get("randomization") is None:
            cfg["randomization"] = {}
        if task == "terrain":
            if cfg.get("terrain") is None:
                cfg["terrain"] = {}
            if cfg.get("randomization") is None:
                # The terrain makes real slopes: gravity stays untilted.
                cfg["randomization"] = {"slope_deg": [0.0, 0.0]}
        try:
            text = json.dumps(cfg, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise _core.ShellflipError(f"env config is not valid JSON: {e}") from None
        self.mjcf = str(mjcf)
        self.task = task
        self._core = _core.Env(self.mjcf, text)
        self.action = action
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(self._core.obs_dim,), dtype=np.float64
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self._core.action_dim,), dtype=np.float64)
        self.render_mode = None

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self._core.dt

    @property
    def config(self) -> dict:
        """The env config in force (push included)."""
        return json.loads(self._core.config_json)

    @property
    def episode_over(self) -> bool:
        """The current episode has ended (its trace is complete)."""
        return self._core.episode_over

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Starts an episode.

        ``seed`` seeds the Rust reset directly (the same seed as ``shellflip
        eval``'s episode gives the same start); without one, the next seed is
        drawn from ``self.np_random``. ``options``: ``push`` (as the
        constructor's; kept for later episodes) and ``start`` (a dict of
        ``roll``, ``roll_rate`` and ``legs``, four hip angles, instead of the
        seeded perturbation).
        """
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) \
                    or not 0 <= seed < 2**64:
                raise _core.ShellflipError(f"seed must be an integer in [0, 2^64), got {seed!r}")
            seed = int(seed)
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63))
        options = options or {}
        unknown = set(options) - {"push", "start"}
        if unknown:
            raise _core.ShellflipError(f"unknown reset option(s) {sorted(unknown)} (push, start)")
        if "push" in options:
            p = _push(options["push"])
            if p is None:
                self._core.set_push(None)
            else:
                self._core.set_push(p["force_n"], p["start_s"], p["duration_s"])
        if "start" in options:
            s = options["start"]
            try:
                roll = float(s.get("roll", 0.0))
                roll_rate = float(s.get("roll_rate", 0.0))
                legs = [float(v) for v in s.get("legs", [0.0] * 4)]
            except (AttributeError, TypeError, ValueError, OverflowError):
                raise _core.ShellflipError("start must be a dict of roll, roll_rate and legs (4 numbers)") from None
            if len(legs) != 4 or set(s) - {"roll", "roll_rate", "legs"}:
                raise _core.ShellflipError("start must be a dict of roll, roll_rate and legs (4 numbers)")
            return self._core.reset_to(roll, roll_rate, legs, seed)
        return self._core.reset(seed)

    def step(self, action):
        """One control step: ``(obs, reward, terminated, truncated, info)``."""
        return self._core.step(action)
