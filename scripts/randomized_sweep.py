#!/usr/bin/env python3
"""Success rate of each controller on the randomized task with the slope or the friction pinned.

For every controller and every value, runs ``shellflip eval --randomization FILE --json`` with
the randomized task's default ranges except the one pinned: the slope across the rolling
direction (positive: downhill along world +y, azimuth 90°; negative: along −y, azimuth 270°)
or the ground friction. Writes one JSON file::

    {"episodes": N, "seed": S,
     "slope_deg": {"values": [...], "rows": {"pid": [row, ...], ...}},
     "friction": {"values": [...], "rows": {...}}}

where each row is the controller's ``eval --json`` object at that value.
``scripts/plot_randomized.py`` draws the figures from it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from shellflip_mcap import LogError, run_cli

ROOT = Path(__file__).resolve().parents[1]
CLASSICAL = ("pid", "lqr", "energy", "swing", "bangbang")


def pinned(kind: str, value: float) -> dict:
    """The randomization overrides that pin ``kind`` (``slope_deg`` or ``friction``) at ``value``."""
    if kind == "slope_deg":
        return {"slope_deg": [abs(value), abs(value)],
                "slope_azimuth_deg": [90.0, 90.0] if value >= 0 else [270.0, 270.0]}
    return {"friction": [value, value]}


def evaluate(exe: Path, mjcf: str, controller: str, policy: str | None, overrides: dict,
             episodes: int, seed: int, threads: int) -> dict:
    """One ``eval --json`` row of ``controller`` on the randomized task with ``overrides``."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(overrides, f)
        ranges = f.name
    try:
        cmd = [str(exe), "eval", mjcf, "--controller", controller.split("@")[0], "--randomization", ranges,
               "--episodes", str(episodes), "--seed", str(seed), "--threads", str(threads), "--json"]
        if policy:
            cmd += ["--policy", policy]
        proc = subprocess.run(cmd, capture_output=True, text=True)
    finally:
        os.unlink(ranges)
    if proc.returncode != 0:
        raise LogError(f"{controller}: {proc.stderr.strip()}")
    return json.loads(proc.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mjcf")
    parser.add_argument("--out", required=True, help="JSON file to write")
    parser.add_argument("--controllers", default=",".join(CLASSICAL),
                        help="comma-separated; ddpg@NAME=DIR adds a trained policy named NAME")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=2000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--slopes", default="-10,-7.5,-5,-2.5,0,2.5,5,7.5,10")
    parser.add_argument("--frictions", default="0.3,0.45,0.6,0.75,0.9,1.05,1.2")
    args = parser.parse_args()
    exe = ROOT / "target" / "release" / "shellflip"
    if not exe.is_file():
        raise LogError(f"{exe} not found: run `cargo build --release` first")
    controllers = []
    for c in args.controllers.split(","):
        if "=" in c:
            name, policy = c.split("=", 1)
            controllers.append((name, policy))
        else:
            controllers.append((c, None))
    out = {"episodes": args.episodes, "seed": args.seed}
    for kind, values in (("slope_deg", args.slopes), ("friction", args.frictions)):
        vals = [float(v) for v in values.split(",")]
        rows = {}
        for name, policy in controllers:
            rows[name] = []
            for v in vals:
                row = evaluate(exe, args.mjcf, name, policy, pinned(kind, v), args.episodes, args.seed,
                               args.threads)
                rows[name].append(row)
                print(f"{kind} {v:g} {name}: {100 * row['success_rate']:.0f} %", file=sys.stderr)
        out[kind] = {"values": vals, "rows": rows}
    tmp = Path(args.out).with_suffix(".partial")
    tmp.write_text(json.dumps(out))
    tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    run_cli(main)
