#!/usr/bin/env python3
"""Figures of the terrain task: success against roughness and against step rise.

Reads eval logs of the terrain task (``shellflip eval --task terrain --log``), whose every
``episode_start`` holds the episode's ground. Two figures, one line per log (controller):
success rate and median adjustment time of the rough-ground episodes against their roughness
amplitude (the largest height above or depth below the start's ground on the terrain, as the
generator draws it: docs/task.md, "The terrain task"), and of the stair episodes against the
rise of one step. Episodes are put in ``--bins`` equal bins between the smallest and largest
value any log holds; the unpushed episodes count.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from plot_randomized import label_success_and_time
from shellflip_mcap import LogError, Run, read_runs, run_cli

#: Half the side of the generated terrain (m) and its vertices along a side: the generator
#: scales rough ground so that its largest |height| on these vertices is the drawn amplitude.
HALF_SIDE_M = 4.0
VERTICES = 81

#: What each figure puts on its x axis: the ground kind, its label, and the file written.
FIGURES = {
    "rough": ("roughness amplitude (cm)", "success_vs_roughness.png"),
    "stairs": ("step rise (cm)", "success_vs_step_rise.png"),
}


def rough_amplitude(ground: dict) -> float:
    """The largest |height| of rough ``ground`` on the terrain's vertices (m)."""
    side = np.linspace(-HALF_SIDE_M, HALF_SIDE_M, VERTICES)
    x, y = np.meshgrid(side, side)
    h = -ground["origin_m"] * np.ones_like(x)
    for w in ground["waves"]:
        s = x * np.cos(w["direction"]) + y * np.sin(w["direction"])
        h += w["amplitude_m"] * np.cos(w["wavenumber"] * s + w["phase"])
    return float(np.abs(h).max())


def measure(ground: dict) -> float:
    """The x value of an episode's ground in its figure (cm)."""
    if ground["kind"] == "rough":
        return 100 * rough_amplitude(ground)
    return 100 * ground["rise_m"]


def points(run: Run, kind: str) -> list[tuple[float, float | None]]:
    """(x, adjustment time or None if not recovered) of the run's unpushed episodes of ``kind``."""
    out = []
    for e in run.plain:
        if e.ground is not None and e.ground["kind"] == kind:
            time = None if e.recovered_since is None else e.recovered_since - float(e.t[0])
            out.append((measure(e.ground), time))
    return out


def plot(runs: list[Run], kind: str, bins: int) -> Figure:
    """Success rate (%, left) and median adjustment time of the recovered (right) against the
    kind's measure, one line per run; a bin without episodes is left out."""
    label, _ = FIGURES[kind]
    per_run = [points(r, kind) for r in runs]
    xs = [x for p in per_run for x, _ in p]
    edges = np.linspace(min(xs), max(xs), bins + 1)
    centres = (edges[:-1] + edges[1:]) / 2
    fig, (ax, times) = plt.subplots(1, 2, figsize=(11, 4))
    for run, pts in zip(runs, per_run):
        which = np.clip(np.digitize([x for x, _ in pts], edges[1:-1]), 0, bins - 1)
        rate, median = [], []
        for b in range(bins):
            inside = [t for (_, t), w in zip(pts, which) if w == b]
            done = [t for t in inside if t is not None]
            rate.append(100 * len(done) / len(inside) if inside else np.nan)
            median.append(float(np.median(done)) if done else np.nan)
        ax.plot(centres, rate, marker="o", label=run.label())
        times.plot(centres, median, marker="o", label=run.label())
    label_success_and_time(ax, times, label)
    n = len(per_run[0])
    fig.suptitle(f"terrain task, {kind} episodes ({n} of the first log's), {bins} bins", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--logs", nargs="+", required=True, help="eval logs of the terrain task")
    parser.add_argument("--out", type=Path, required=True, help="directory for the PNG files")
    parser.add_argument("--bins", type=int, default=4, help="bins along each x axis (default 4)")
    args = parser.parse_args()
    if not args.out.is_dir():
        raise LogError(f"{args.out}: not a directory")
    if not 1 <= args.bins <= 50:
        raise LogError(f"--bins must be from 1 to 50, got {args.bins}")
    runs = read_runs(args.logs)
    for run in runs:
        if not any(e.ground is not None for e in run.episodes):
            raise LogError(f"{run.path}: no terrain episodes in it (a log of eval --task terrain)")
    for kind, (_, name) in FIGURES.items():
        if not any(points(r, kind) for r in runs):
            raise LogError(f"no {kind} episodes in the logs")
        plot(runs, kind, args.bins).savefig(args.out / name, dpi=110)
        print(args.out / name)
    return 0


if __name__ == "__main__":
    run_cli(main)
