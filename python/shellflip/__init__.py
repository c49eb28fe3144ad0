"""shellflip's recovery task as a Gymnasium environment, backed by the Rust environment.

``import shellflip`` registers ``shellflip/Recovery-v0``::

    import gymnasium as gym
    import shellflip

    env = gym.make("shellflip/Recovery-v0", mjcf="mjcf/robot.xml")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Reset, physics, reward, termination, push and the recovered criterion are the
``shellflip`` binary's own (the same Rust code); see ``docs/python.md``.

The definitions both sides use come from the Rust code, once: ``OBS_FIELDS``
(the observation's entries), ``ACTOR_FEATURES`` (the exported actor's inputs),
``PAPER_TABLE2`` (the paper's figures: adjustment time s, swing periods, push
adjustment time s, push tolerance relative to DDPG's), ``ROLL_HYSTERESIS``
(rad, of the swing-period count) and ``STANDARD_PUSH``.
"""

from __future__ import annotations

import gymnasium

from shellflip._core import (
    ACTION_MODES,
    ACTOR_FEATURES,
    JOINT_NAMES,
    OBS_DIM,
    OBS_FIELDS,
    PAPER_TABLE2,
    PROPRIO_FIELDS,
    ROLL_HYSTERESIS,
    STANDARD_PUSH,
    ShellflipError,
    episode_seed,
    rust_step_rate,
)
from shellflip.env import TASKS, RecoveryEnv
from shellflip.log import McapLog, evaluate

__all__ = [
    "ACTION_MODES",
    "ACTOR_FEATURES",
    "JOINT_NAMES",
    "OBS_DIM",
    "OBS_FIELDS",
    "PAPER_TABLE2",
    "PROPRIO_FIELDS",
    "ROLL_HYSTERESIS",
    "STANDARD_PUSH",
    "TASKS",
    "McapLog",
    "RecoveryEnv",
    "ShellflipError",
    "episode_seed",
    "evaluate",
    "rust_step_rate",
]

ENV_ID = "shellflip/Recovery-v0"

if ENV_ID not in gymnasium.registry:
    # The episode's time limit is the env config's (truncated=True from Rust),
    # so Gymnasium adds no TimeLimit wrapper of its own.
    gymnasium.register(id=ENV_ID, entry_point="shellflip.env:RecoveryEnv")
