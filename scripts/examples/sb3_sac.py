#!/usr/bin/env python3
"""Stable-Baselines3 SAC on shellflip's recovery task, evaluated like ``shellflip eval``.

Trains SAC on ``shellflip/Recovery-v0`` (the Rust environment through the
``shellflip`` module) for ``--steps`` env steps or ``--minutes`` of wall time,
whichever comes first, then runs the policy (deterministic) on the episodes
``shellflip eval --seed S --episodes N --push F`` runs and writes them as an
MCAP log that ``shellflip compare`` and ``scripts/table2.py`` read::

    .venv/bin/python scripts/examples/sb3_sac.py mjcf/robot.xml --steps 250000 --log sac.mcap
    target/release/shellflip compare sac.mcap ddpg.mcap

Prints one JSON line: steps trained, wall time, and the evaluation's success
rate and median adjustment time. Bad input: one line ``error: …``, exit 2.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mjcf", type=Path, help="the robot's MJCF file (mjcf/robot.xml)")
    p.add_argument("--steps", type=int, default=250_000, help="env steps to train at most (default 250000, as `train`)")
    p.add_argument("--minutes", type=float, default=None, help="wall-time budget for training (default: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the agent, the training resets and the evaluation")
    p.add_argument("--episodes", type=int, default=20, help="evaluation episodes (default 20)")
    p.add_argument("--push", type=float, default=10.0,
                   help="also evaluate the same episodes pushed with this force in N "
                        "(default 10; 0: no pushed episodes)")
    p.add_argument("--log", type=Path, required=True, help="the evaluation's MCAP log (RUN.mcap)")
    p.add_argument("--learning-starts", type=int, default=5_000, help="random steps before learning (default 5000)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1, as `train`)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.steps < 1 or args.episodes < 1 or args.threads < 1 or args.learning_starts < 0:
        raise ValueError("--steps, --episodes and --threads must be at least 1, --learning-starts at least 0")
    if args.minutes is not None and not args.minutes > 0:
        raise ValueError("--minutes must be positive")
    if not args.mjcf.is_file():
        raise ValueError(f"cannot load {args.mjcf}: no such file")

    import gymnasium as gym
    import numpy as np
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    import shellflip

    torch.set_num_threads(args.threads)
    env = gym.make("shellflip/Recovery-v0", mjcf=str(args.mjcf))
    env.reset(seed=args.seed)
    model = SAC("MlpPolicy", env, seed=args.seed, learning_starts=args.learning_starts,
                gamma=0.995, verbose=0, device="cpu")

    class WallClock(BaseCallback):
        """Stops training once the wall-time budget is spent."""

        def __init__(self, seconds: float | None):
            super().__init__()
            self.deadline = None if seconds is None else time.monotonic() + seconds

        def _on_step(self) -> bool:
            return self.deadline is None or time.monotonic() < self.deadline

    start = time.monotonic()
    model.learn(total_timesteps=args.steps,
                callback=WallClock(None if args.minutes is None else args.minutes * 60))
    train_s = time.monotonic() - start

    def policy(obs):
        action, _ = model.predict(np.asarray(obs), deterministic=True)
        return action

    results = shellflip.evaluate(
        policy, args.mjcf, episodes=args.episodes, seed=args.seed,
        push=args.push if args.push != 0 else None, log=args.log, controller="sac",
        parameters={"algorithm": "SAC (stable-baselines3)", "steps": model.num_timesteps,
                    "train_s": train_s, "seed": args.seed, "learning_starts": args.learning_starts,
                    "gamma": 0.995, "threads": args.threads, "env": env.unwrapped.config},
    )
    plain = [r for r in results if r["push"] is None]
    times = [r["recovered_since"] for r in plain if r["recovered"]]
    print(json.dumps({
        "steps": model.num_timesteps,
        "train_s": round(train_s, 1),
        "episodes": len(plain),
        "success_rate": len(times) / len(plain),
        "adjustment_time_median_s": statistics.median(times) if times else None,
        "log": str(args.log),
    }))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except Exception as e:  # shellflip.ShellflipError and the like: one line, no traceback
        if type(e).__name__ != "ShellflipError":
            raise
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
