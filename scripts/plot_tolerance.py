#!/usr/bin/env python3
"""Figure: the tolerated push force against the push's start time, one line per controller.

Reads, one file per controller, the eval logs that ``shellflip eval --controller C
--tolerance worst --log FILE.mcap`` writes (the curve is in the log's summary) or the JSON rows
that the same command prints with ``--json``, and draws, for each, the largest force survived by ≥ 9 of 10
seeded starts at each push time — the smaller of the two directions solid, both
directions as a shaded band — and marks the worst time (the worst-case tolerance).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from shellflip_mcap import LogError, read_run, run_cli


def read_row(path: Path) -> dict:
    """One controller's eval row with its worst-case curve, from an eval log (``.mcap``) or
    the JSON ``eval --json`` printed; LogError if it has none."""
    if path.suffix == ".mcap":
        run = read_run(path)
        if run.truncated:
            raise LogError(f"{path}: cut off before its summary")
        row = {"controller": run.controller, "worst_tolerance": run.worst_tolerance}
        return _checked(path, row)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except OSError as e:
        raise LogError(f"{path}: {e.strerror}") from None
    try:
        row = json.loads(text.strip().splitlines()[-1] if text.strip() else "")
    except json.JSONDecodeError:
        raise LogError(f"{path}: not the JSON of `shellflip eval --json`") from None
    return _checked(path, row)


def _checked(path: Path, row: object) -> dict:
    """``row`` if it carries a well-formed worst-case curve; LogError otherwise."""
    worst = row.get("worst_tolerance") if isinstance(row, dict) else None
    if not isinstance(worst, dict) or not worst.get("curve"):
        raise LogError(f"{path}: no worst-case curve (run eval with --tolerance worst)")
    for p in worst["curve"]:
        if not all(isinstance(p.get(k), (int, float)) for k in ("t_s", "positive_n", "negative_n")):
            raise LogError(f"{path}: a curve point lacks t_s, positive_n or negative_n")
    return row


#: ``eval --tolerance worst``'s default push-time step (s) and force resolution (N).
DEFAULT_SEARCH = (0.25, 5.0)


def label(row: dict) -> str:
    """The legend's name of a row: the controller, and the search's grid when it is not the
    default one (rows of older binaries carry no ``search``: the controller alone)."""
    s = row["worst_tolerance"].get("search")
    if s is None or (s["step_s"], s["resolution_n"]) == DEFAULT_SEARCH:
        return row["controller"]
    return f"{row['controller']} (every {s['step_s']:g} s, {s['resolution_n']:g} N)"


def plot(rows: list[dict]) -> Figure:
    """The figure: tolerated force (N) against push time (s), one line per controller."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for row in rows:
        curve = row["worst_tolerance"]["curve"]
        t = [p["t_s"] for p in curve]
        pos = [p["positive_n"] for p in curve]
        neg = [p["negative_n"] for p in curve]
        low = [min(a, b) for a, b in zip(pos, neg)]
        high = [max(a, b) for a, b in zip(pos, neg)]
        (line,) = ax.plot(t, low, marker=".", label=label(row))
        ax.fill_between(t, low, high, color=line.get_color(), alpha=0.15, linewidth=0)
        w = row["worst_tolerance"]
        ax.plot([w["time_s"]], [w["force_n"]], marker="v", markersize=9, color=line.get_color(),
                linestyle="none")
    ax.set_xlabel("push start time (s)")
    ax.set_ylabel("tolerated force (N, 0.2 s push, ≥ 9/10 starts)")
    ax.set_title("Worst-case push tolerance: smaller direction (line), both (band), worst (▼)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rows", nargs="+", type=Path, metavar="ROW.json",
                        help="the --log (.mcap) or --json output of shellflip eval --tolerance worst, "
                             "one file per controller")
    parser.add_argument("--out", required=True, type=Path, metavar="FILE.png", help="the figure to write")
    parser.add_argument("--dpi", type=int, default=100, help="resolution (default 100)")
    args = parser.parse_args()
    rows = [read_row(p) for p in args.rows]
    fig = plot(rows)
    # Written next to the target and renamed: a failed write leaves no half figure.
    tmp = args.out.with_name(args.out.name + ".tmp")
    try:
        fig.savefig(tmp, dpi=args.dpi, format="png")
        tmp.replace(args.out)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise LogError(f"{args.out}: {e.strerror}") from None
    plt.close(fig)
    print(args.out)
    return 0


if __name__ == "__main__":
    run_cli(main)
