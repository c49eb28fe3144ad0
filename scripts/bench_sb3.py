#!/usr/bin/env python3
"""Training throughput of shellflip's DDPG against Stable-Baselines3's DDPG, measured in one run.

Both learn on the same physics at the same settings: SB3's ``DDPG`` on the project's own
Gymnasium env (``shellflip/Recovery-v0``, the Rust environment) with an actor of 64 × 64, a
critic of 128 × 128, batch 256, one update every 2 env steps, buffer 200 000, γ 0.995, τ 0.005,
Gaussian exploration noise 0.5, one torch thread, learning from the first full batch; shellflip's
is ``shellflip bench``'s training measurement (the default hyperparameters, no warm-up, one torch
thread). The ratio is the learner stacks' alone. The two are alternated ``--reps`` times::

    .venv/bin/python scripts/bench_sb3.py mjcf/robot.xml --steps 5000 --reps 2

Prints one line per measurement, then one JSON line (every rate, each repetition's ratio, the
ratio of the best rates). Bad input: one line ``error: …``, exit 2.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import time
from pathlib import Path

from shellflip_mcap import LogError, run_cli

ROOT = Path(__file__).resolve().parents[1]
BATCH = 256


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mjcf", type=Path, help="the robot's MJCF file (mjcf/robot.xml)")
    p.add_argument("--steps", type=int, default=5_000, help="env steps with learning per measurement (default 5000)")
    p.add_argument("--reps", type=int, default=2, help="alternating repetitions of the pair (default 2)")
    p.add_argument("--binary", type=Path, default=ROOT / "target" / "release" / "shellflip",
                   help="the shellflip binary (default target/release/shellflip)")
    return p.parse_args(argv)


def sb3_rate(mjcf: Path, steps: int) -> float:
    """Env steps per second of SB3's DDPG learning on ``shellflip/Recovery-v0`` for ``steps`` steps."""
    import gymnasium as gym
    import numpy as np
    import torch
    from stable_baselines3 import DDPG
    from stable_baselines3.common.noise import NormalActionNoise

    import shellflip  # registers shellflip/Recovery-v0

    torch.set_num_threads(1)
    try:
        env = gym.make("shellflip/Recovery-v0", mjcf=str(mjcf))
    except shellflip.ShellflipError as e:
        raise LogError(str(e)) from None
    model = DDPG(
        "MlpPolicy", env, learning_rate=3e-4, buffer_size=200_000, learning_starts=BATCH,
        batch_size=BATCH, tau=0.005, gamma=0.995, train_freq=(2, "step"), gradient_steps=1,
        action_noise=NormalActionNoise(np.zeros(1), 0.5 * np.ones(1)),
        policy_kwargs={"net_arch": {"pi": [64, 64], "qf": [128, 128]}}, seed=0, device="cpu",
    )
    model.learn(BATCH)  # the first batch, untimed: updates from here on
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def shellflip_rate(binary: Path, mjcf: Path, steps: int) -> float:
    """``shellflip bench``'s training throughput with DDPG updates (env steps/s), its other
    measurements cut short."""
    cmd = [str(binary), "bench", str(mjcf), "--steps", "2000", "--log-episodes", "1",
           "--train-steps", str(steps), "--live-steps", "100", "--live-reps", "1"]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise LogError(f"shellflip bench failed: {out.stderr.strip().splitlines()[-1:]}")
    m = re.search(r"^training: (\d+) env steps/s with DDPG updates", out.stdout, re.M)
    if m is None:
        raise LogError("shellflip bench printed no training line")
    return float(m.group(1))


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.steps < 1 or args.reps < 1:
        raise LogError("--steps and --reps must be at least 1")
    if not args.mjcf.is_file():
        raise LogError(f"cannot load {args.mjcf}: no such file")
    if not args.binary.is_file():
        raise LogError(f"no shellflip binary at {args.binary} (cargo build --release)")
    ours, theirs = [], []
    for rep in range(args.reps):
        theirs.append(sb3_rate(args.mjcf, args.steps))
        print(f"rep {rep + 1}: Stable-Baselines3 DDPG {theirs[-1]:.0f} env steps/s", flush=True)
        ours.append(shellflip_rate(args.binary, args.mjcf, args.steps))
        print(f"rep {rep + 1}: shellflip DDPG {ours[-1]:.0f} env steps/s "
              f"(ratio {ours[-1] / theirs[-1]:.2f})", flush=True)
    print(json.dumps({
        "steps": args.steps,
        "shellflip_env_steps_per_s": ours,
        "sb3_env_steps_per_s": theirs,
        "ratios": [a / b for a, b in zip(ours, theirs)],
        "ratio_of_best": max(ours) / max(theirs),
    }))
    return 0


if __name__ == "__main__":
    run_cli(main)
