#!/usr/bin/env python3
"""Python ``env.step`` rate vs the Rust ``Env::step`` rate on the same model, measured in one run.

Both step the same model with the default config (episodes too long to end)
and the same square-wave actions as ``shellflip bench``; the Python side goes
through ``gymnasium.make("shellflip/Recovery-v0")`` with its default wrappers,
as an agent would. Prints both rates and their ratio (target ≥ 0.8).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import shellflip


def python_rate(mjcf: str, steps: int) -> float:
    env = gym.make("shellflip/Recovery-v0", mjcf=mjcf, config={"time_limit_s": 1e9})
    env.reset(seed=0)
    actions = (np.array([0.3]), np.array([-0.3]))
    start = time.perf_counter()
    for i in range(steps):
        env.step(actions[(i // 50) % 2])
    return steps / (time.perf_counter() - start)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mjcf", type=Path, help="the robot's MJCF file (mjcf/robot.xml)")
    p.add_argument("--steps", type=int, default=20_000, help="env steps per measurement (default 20000)")
    p.add_argument("--rounds", type=int, default=3,
                   help="alternating measurements of each (default 3; the best counts)")
    args = p.parse_args()
    if args.steps < 1 or args.rounds < 1:
        print("error: --steps and --rounds must be at least 1", file=sys.stderr)
        return 2
    mjcf = str(args.mjcf)
    rust, python = [], []
    try:
        for _ in range(args.rounds):
            rust.append(shellflip.rust_step_rate(mjcf, args.steps))
            python.append(python_rate(mjcf, args.steps))
    except shellflip.ShellflipError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    r, py = max(rust), max(python)
    print(f"env.step: Rust Env::step {r:.0f} steps/s, Python env.step {py:.0f} steps/s, ratio python/rust {py / r:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
