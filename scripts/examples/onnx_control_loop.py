#!/usr/bin/env python3
"""The control loop a robot runs with ``shellflip export RUN --onnx policy.onnx``.

ONNX Runtime alone computes every action; the Gymnasium env stands in for the
robot (its sensors give the observation, its servos take the action). Runs the
episodes ``shellflip eval --seed S --episodes N`` runs and prints one JSON
line: per episode its seed, whether it recovered and when the recovered hold
began, and the per-action latency of ONNX Runtime on one thread::

    .venv/bin/python scripts/examples/onnx_control_loop.py policy.onnx mjcf/robot.xml --episodes 20

Bad input: one line ``error: …``, exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import gymnasium as gym
import numpy as np
import onnxruntime as ort

import shellflip


def control_loop(session: ort.InferenceSession, env: gym.Env, seed: int) -> tuple[dict, list[float]]:
    """One episode from ``seed``: sense, act with ONNX Runtime, hold the action one period."""
    obs, _ = env.reset(seed=seed)
    latencies = []
    while True:
        x = np.asarray(obs, dtype=np.float32).reshape(1, -1)  # the sensors' observation
        t0 = time.perf_counter()
        action = session.run(["action"], {"observation": x})[0][0]  # in [-1, 1]
        latencies.append(time.perf_counter() - t0)
        obs, _, terminated, truncated, info = env.step(action)  # the servos, one control period
        if terminated or truncated:
            return {"seed": seed, "recovered": bool(terminated),
                    "recovered_since": info["recovered_since"] if terminated else None}, latencies


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("policy", help="the .onnx file of `shellflip export RUN --onnx`")
    p.add_argument("mjcf", help="the robot's MJCF file (mjcf/robot.xml)")
    p.add_argument("--episodes", type=int, default=20, help="episodes (default 20, as `eval`)")
    p.add_argument("--seed", type=int, default=0, help="seed of the batch, as `eval --seed` (default 0)")
    args = p.parse_args(argv)
    if not 1 <= args.episodes <= 10_000:
        raise shellflip.ShellflipError(f"--episodes must be in 1..=10000, got {args.episodes}")
    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    try:
        session = ort.InferenceSession(args.policy, options, providers=["CPUExecutionProvider"])
    except Exception as e:  # ONNX Runtime raises its own types for missing and malformed files
        raise shellflip.ShellflipError(f"cannot load {args.policy}: {str(e).splitlines()[0]}") from None
    hz = float(session.get_modelmeta().custom_metadata_map["control_hz"])
    env = gym.make("shellflip/Recovery-v0", mjcf=args.mjcf, config={"control_hz": hz})
    episodes, latencies = [], []
    for i in range(args.episodes):
        result, lat = control_loop(session, env, shellflip.episode_seed(args.seed, i))
        episodes.append(result)
        latencies += lat
    us = np.array(latencies) * 1e6
    print(json.dumps({"episodes": episodes, "actions": len(us), "control_hz": hz,
                      "latency_us": {"median": float(np.median(us)), "p99": float(np.percentile(us, 99)),
                                     "max": float(us.max())}}))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (shellflip.ShellflipError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
