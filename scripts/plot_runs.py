#!/usr/bin/env python3
"""Figures like the paper's Figs. 7–12 from shellflip MCAP logs.

For each run (controller) one figure without the push (Figs. 7–9) and one with
it (Figs. 10–12), and one overlay of all runs of each kind: foot position x,
foot speed ẋ, leg angle θ, its rate θ̇ and the roll φ against time. The push
window is shaded grey and the recovered hold window green. The episode shown is
the first unpushed one (or ``--episode K``, the K-th unpushed) and the pushed
episode with the same seed.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from shellflip_mcap import Episode, LogError, Run, read_runs, run_cli

#: The panels: state field, axis label.
PANELS = (
    ("x", "foot position x (m)"),
    ("x_dot", "foot speed ẋ (m/s)"),
    ("theta", "leg angle θ (rad)"),
    ("theta_dot", "leg rate θ̇ (rad/s)"),
    ("phi", "roll φ (rad, unwrapped)"),
)


def series(ep: Episode, key: str):
    """A panel's values: the logged field, with φ unwrapped (it jumps ±2π at upright)."""
    values = ep.states[key]
    return np.unwrap(values) if key == "phi" else values


def pick(run: Run, pushed: bool, episode: int = 0) -> Episode | None:
    """The ``episode``-th unpushed episode, or the pushed one with its seed; None if absent."""
    plain = run.plain
    if episode >= len(plain):
        raise LogError(f"{run.path}: --episode {episode} but only {len(plain)} unpushed episodes")
    base = plain[episode]
    if not pushed:
        return base
    return next((e for e in run.pushed if e.seed == base.seed), None)


def _axes(title: str) -> tuple[Figure, list]:
    fig, axes = plt.subplots(len(PANELS), 1, sharex=True, figsize=(7.0, 8.5), layout="constrained")
    fig.suptitle(title)
    for ax, (_, label) in zip(axes, PANELS):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time t (s)")
    return fig, list(axes)


def _shade_push(axes: list, ep: Episode) -> None:
    """Shades the push window grey."""
    if ep.push is not None:
        p = ep.push
        for ax in axes:
            ax.axvspan(p["start_s"], p["start_s"] + p["duration_s"], color="0.6", alpha=0.4, lw=0)


def _shade_recovered(axes: list, ep: Episode) -> None:
    """Shades the recovered hold window green (from its start to the episode's end)."""
    if ep.recovered_since is not None:
        end = next(e["t"] for e in ep.events if e["kind"] == "recovered")
        for ax in axes:
            ax.axvspan(ep.recovered_since, end, color="green", alpha=0.15, lw=0)


def _describe(ep: Episode) -> str:
    how = f"recovered from {ep.recovered_since:.2f} s" if ep.recovered_since is not None else ep.end
    push = f", push {ep.push['force_n']:g} N at {ep.push['start_s']:g} s" if ep.push else ", no push"
    return f"seed {ep.seed}{push}: {how}"


def plot_controller(run: Run, pushed: bool, episode: int = 0) -> Figure | None:
    """One run's episode, five panels with one line each; None if it has no such episode."""
    ep = pick(run, pushed, episode)
    if ep is None:
        return None
    kind = "with" if pushed else "without"
    fig, axes = _axes(f"{run.controller} control {kind} interference\n{_describe(ep)}")
    for ax, (key, _) in zip(axes, PANELS):
        ax.plot(ep.t, series(ep, key), color="C0", lw=1.2, label=run.controller)
    _shade_push(axes, ep)
    _shade_recovered(axes, ep)
    axes[0].legend(loc="upper right", fontsize=8)
    return fig


def plot_overlay(runs: list[Run], pushed: bool, episode: int = 0) -> Figure | None:
    """All runs' episodes of one kind, five panels with one line per run; None if none has one."""
    picked = [(i, r, pick(r, pushed, episode)) for i, r in enumerate(runs)]
    picked = [(i, r, e) for i, r, e in picked if e is not None]
    if not picked:
        return None
    kind = "with" if pushed else "without"
    fig, axes = _axes(f"all controllers {kind} interference (episode {episode})")
    for i, run, ep in picked:
        label = f"{run.label()}: {'recovered' if ep.recovered_since is not None else ep.end}"
        for ax, (key, _) in zip(axes, PANELS):
            ax.plot(ep.t, series(ep, key), color=f"C{i}", lw=1.0, label=label)
    _shade_push(axes, picked[0][2])
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=8)
    return fig


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def write_figures(runs: list[Run], out: Path, episode: int = 0, dpi: int = 100) -> list[Path]:
    """Writes every figure as PNG into ``out``; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, Figure | None]] = []
    for run in runs:
        name = _slug(run.label())
        figures.append((f"{name}_nopush.png", plot_controller(run, False, episode)))
        figures.append((f"{name}_push.png", plot_controller(run, True, episode)))
    figures.append(("overlay_nopush.png", plot_overlay(runs, False, episode)))
    figures.append(("overlay_push.png", plot_overlay(runs, True, episode)))
    written = []
    for filename, fig in figures:
        if fig is None:
            continue
        fig.savefig(out / filename, dpi=dpi)
        plt.close(fig)
        written.append(out / filename)
    return written


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RUN.mcap", help="eval logs written by shellflip eval --log")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="directory for the PNG files")
    parser.add_argument("--episode", type=int, default=0, metavar="K",
                        help="plot the K-th unpushed episode and its pushed twin (default 0)")
    parser.add_argument("--dpi", type=int, default=100, help="resolution of the PNG files (default 100)")
    args = parser.parse_args()
    if args.episode < 0:
        raise LogError("--episode must be ≥ 0")
    runs = read_runs(args.runs)
    empty = [str(r.path) for r in runs if not r.plain]
    if empty:
        raise LogError(f"{empty[0]}: no unpushed episode to plot")
    for path in write_figures(runs, args.out, args.episode, args.dpi):
        print(path)
    return 0


if __name__ == "__main__":
    run_cli(main)
