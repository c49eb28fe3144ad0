#!/usr/bin/env python3
"""Figures of the randomized task: success against slope and against friction, recovery times.

``--sweep SWEEP.json`` (written by ``scripts/randomized_sweep.py``) gives two figures, success
rate (and the median adjustment time) against the slope across the rolling direction
(−10°…10°) and against the ground friction, one line per controller. ``--logs A.mcap …``
(``shellflip eval --task randomized --log``) gives the distribution of the adjustment times of
each log's recovered unpushed episodes, one box per log, with its success rate.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from shellflip_mcap import LogError, read_runs, run_cli


def read_sweep(path: Path) -> dict:
    """The sweep's JSON; LogError unless it has both pinned quantities."""
    try:
        sweep = json.loads(path.read_text())
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as e:
        raise LogError(f"{path}: not a sweep of scripts/randomized_sweep.py ({e})") from None
    for kind in ("slope_deg", "friction"):
        part = sweep.get(kind) if isinstance(sweep, dict) else None
        if not isinstance(part, dict) or not isinstance(part.get("rows"), dict):
            raise LogError(f"{path}: no {kind} sweep in it")
        for name, rows in part["rows"].items():
            if len(rows) != len(part["values"]):
                raise LogError(f"{path}: {kind} rows of {name} do not match its values")
    return sweep


def label_success_and_time(ax, times, xlabel: str) -> None:
    """Axes, limits and grids of a success-rate plot (``ax``) beside a median-time plot."""
    for a in (ax, times):
        a.set_xlabel(xlabel)
        a.grid(alpha=0.3)
    ax.set_ylabel("recovered (%)")
    ax.set_ylim(-3, 103)
    times.set_ylabel("median adjustment time (s)")
    times.set_ylim(bottom=0)


def plot_sweep(sweep: dict, kind: str) -> Figure:
    """Success rate (%, left) and median adjustment time of the recovered episodes (right)
    against the pinned ``kind``, one line per controller."""
    part = sweep[kind]
    fig, (ax, times) = plt.subplots(1, 2, figsize=(11, 4))
    for name, rows in part["rows"].items():
        ax.plot(part["values"], [100 * r["success_rate"] for r in rows], marker="o", label=name)
        medians = [r["adjustment_time_s"]["median"] if r["adjustment_time_s"] else float("nan") for r in rows]
        times.plot(part["values"], medians, marker="o", label=name)
    label = {"slope_deg": "slope across the rolling direction (°, + downhill along +y)",
             "friction": "ground friction coefficient"}[kind]
    label_success_and_time(ax, times, label)
    fig.suptitle(f"randomized task, {kind.split('_')[0]} pinned: {sweep['episodes']} episodes per point "
                 f"(seed {sweep['seed']})", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_times(paths: list[str]) -> Figure:
    """Adjustment-time distributions of the recovered unpushed episodes, one box per log."""
    runs = read_runs(paths)
    data, labels = [], []
    for run in runs:
        plain = run.plain
        times = [e.recovered_since - float(e.t[0]) for e in plain if e.recovered_since is not None]
        share = 100 * len(times) / max(len(plain), 1)
        data.append(times)
        name = run.label().replace(" (", "\n(")  # the file's stem on a line of its own
        labels.append(f"{name}\n{share:.1f} % of {len(plain)}")
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(runs)), 4.5))
    ax.boxplot(data, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    ax.set_ylabel("adjustment time (s)")
    task = {r.task for r in runs}
    ax.set_title(f"recovery times, task {', '.join(sorted(task))} (box: quartiles, whiskers: 5–95 %)",
                 fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sweep", type=Path, help="JSON of scripts/randomized_sweep.py")
    parser.add_argument("--logs", nargs="+", help="eval logs of the randomized task")
    parser.add_argument("--out", type=Path, required=True, help="directory for the PNG files")
    args = parser.parse_args()
    if args.sweep is None and not args.logs:
        raise LogError("give --sweep, --logs or both")
    if not args.out.is_dir():
        raise LogError(f"{args.out}: not a directory")
    written = []
    if args.sweep is not None:
        sweep = read_sweep(args.sweep)
        for kind, name in (("slope_deg", "success_vs_slope.png"), ("friction", "success_vs_friction.png")):
            plot_sweep(sweep, kind).savefig(args.out / name, dpi=110)
            written.append(args.out / name)
    if args.logs:
        plot_times(args.logs).savefig(args.out / "recovery_times_randomized.png", dpi=110)
        written.append(args.out / "recovery_times_randomized.png")
    for w in written:
        print(w)
    return 0


if __name__ == "__main__":
    run_cli(main)
