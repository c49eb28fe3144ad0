#!/usr/bin/env python3
"""Table 2 of the paper recomputed from shellflip MCAP logs, independently of the Rust code.

The metrics follow docs/task.md ("Table 2 metrics") and ``src/metrics.rs`` exactly,
so ``table2.py --json`` prints what ``shellflip compare --json`` prints:

- adjustment time: sim time from an episode's first step to the start of its
  recovered hold window (unpushed episodes that recovered);
- swing periods: half the changes of rolling direction before |φ| first
  exceeds the edge angle, the direction turning once φ has come back 0.05 rad
  from its latest extremum (unpushed episodes that recovered and crossed the edge);
- push adjustment time: pushed minus unpushed adjustment time, over the seeds
  where both recovered;
- success rates, unstable episodes, the push tolerance from the log's summary,
  and the tolerance relative to the DDPG run's among the files given;
- effort and smoothness over the unpushed episodes: actuator energy (the sum of the
  steps' ∫Σ|τ·q̇| dt), peak hip torque, and action rate (Σ|a_k − a_(k−1)| over the
  episode's duration, up to its end event);
- the task of the run (``nominal``, ``randomized`` or ``terrain``, from the log's parameters),
  and on the terrain task the row of each kind of ground (``by_terrain``: rough, stones,
  stairs, slope, from each episode's ground in its ``episode_start``);
- the worst-case tolerance (``eval --tolerance worst``) from the log's summary, as
  logged: it cannot be recomputed from the episodes;
- each time as median / mean / 90th percentile (linear interpolation, numpy's default).
"""

from __future__ import annotations

import argparse
import json
import math

from shellflip_mcap import Episode, Run, read_runs, run_cli  # first: it sets numpy's thread count

# isort: split
import shellflip

#: Hysteresis on the roll φ (rad) for reading its direction (``metrics::ROLL_HYSTERESIS``,
#: the one value): the gyro's φ̇ carries the legs' chatter, so the rocking is read off φ itself.
ROLL_HYSTERESIS = shellflip.ROLL_HYSTERESIS

#: The paper's Table 2 (``metrics::paper_table2``): adjustment time (s), swing periods,
#: push adjustment time (s), push tolerance relative to DDPG's.
PAPER = shellflip.PAPER_TABLE2


def adjustment_time_s(ep: Episode) -> float | None:
    """Sim time from the episode's first step until its recovered hold window began (s)."""
    since = ep.recovered_since
    return None if since is None else since - float(ep.t[0])


def swing_periods(ep: Episode, edge_angle: float) -> float | None:
    """Full rocking periods before the flip; None when |φ| never exceeds ``edge_angle``.

    Half the changes of rolling direction before |φ| first exceeds the edge
    angle, the direction read off φ itself: it turns once φ has come back
    :data:`ROLL_HYSTERESIS` from its latest extremum (``metrics::swing_periods``).
    """
    phi = ep.states["phi"]
    changes, direction, extremum = 0, 0, phi[0]
    for p in phi:
        if abs(p) > edge_angle:
            return changes / 2.0
        if (direction == 1 and p > extremum) or (direction == -1 and p < extremum):
            extremum = p
            continue
        now = 1 if p > extremum + ROLL_HYSTERESIS else -1 if p < extremum - ROLL_HYSTERESIS else 0
        if now != 0 and now != direction:
            if direction != 0:
                changes += 1
            direction, extremum = now, p
    return None


def actuator_energy_j(ep: Episode) -> float | None:
    """The episode's actuator energy (J), None for a log without it (``metrics::actuator_energy_j``)."""
    total = 0.0
    for e in ep.states["actuator_energy"]:
        total += float(e)
    return total if len(ep.t) and math.isfinite(total) else None


def peak_hip_torque_nm(ep: Episode) -> float | None:
    """The episode's largest |hip torque| (N·m), None for a log without it."""
    v = ep.states["peak_hip_torque"]
    if not len(v) or not all(math.isfinite(x) for x in v):
        return None
    return float(max(v))


def action_rate_per_s(ep: Episode) -> float | None:
    """Σ|a_k − a_(k−1)| over the episode's duration (first step to its end event), per second."""
    a, t = ep.states["action"], ep.t
    end = float(ep.events[-1]["t"]) if ep.events else float(t[-1])
    duration = end - float(t[0])
    if len(a) < 2 or not duration > 0:
        return None
    total = 0.0
    for x, y in zip(a[:-1], a[1:]):
        total += abs(float(y) - float(x))
    return total / duration if math.isfinite(total) else None


def stats(values: list[float]) -> dict | None:
    """Median, mean and 90th percentile, or None for no values.

    Written as ``Stats::of`` computes them (sequential sum over the sorted
    values, ``lo + (hi − lo)·frac`` interpolation) so the floats are identical;
    the percentiles are numpy's default linear method.
    """
    if not values:
        return None
    v = sorted(values)

    def percentile(q: float) -> float:
        pos = q / 100.0 * (len(v) - 1)
        lo, hi = math.floor(pos), math.ceil(pos)
        return v[lo] + (v[hi] - v[lo]) * (pos - lo)

    total = 0.0
    for x in v:
        total += x
    return {"median": percentile(50.0), "mean": total / len(v), "p90": percentile(90.0)}


def table2_row(run: Run) -> dict:
    """One run's row of Table 2, with the keys and order of ``shellflip eval --json``; on the
    terrain task with ``by_terrain``, the row of each ground kind's episodes alone."""
    row = episodes_row(run, run.episodes, run.task, run.push_tolerance_n)
    if run.worst_tolerance is not None:  # absent, not null, as in `compare --json`
        row["worst_tolerance"] = run.worst_tolerance
    kinds: dict[str, list[Episode]] = {}
    for e in run.episodes:
        if e.ground is not None:
            kinds.setdefault(e.ground["kind"], []).append(e)
    if kinds:
        row["by_terrain"] = {k: episodes_row(run, kinds[k], "terrain", None) for k in sorted(kinds)}
    return row


def episodes_row(run: Run, episodes: list[Episode], task: str, tolerance: float | None) -> dict:
    """The Table 2 row of some of ``run``'s episodes."""
    plain = [e for e in episodes if e.push is None]
    pushed = [e for e in episodes if e.push is not None]
    times = [a for a in map(adjustment_time_s, plain) if a is not None]
    periods = [
        p
        for p in (swing_periods(e, run.edge_angle) for e in plain if e.recovered_since is not None)
        if p is not None
    ]
    deltas = []
    for p in pushed:
        base = next((e for e in plain if e.seed == p.seed), None)
        if base is None:
            continue
        a, b = adjustment_time_s(p), adjustment_time_s(base)
        if a is not None and b is not None:
            deltas.append(a - b)

    def rate(episodes: list[Episode]) -> float:
        return sum(e.recovered_since is not None for e in episodes) / max(len(episodes), 1)

    def per_episode(f) -> dict | None:
        return stats([v for v in map(f, plain) if v is not None])

    return {
        "controller": run.controller,
        "task": task,
        "episodes": len(plain),
        "success_rate": rate(plain),
        "unstable_episodes": sum(e.unstable for e in episodes),
        "adjustment_time_s": stats(times),
        "swing_periods": stats(periods),
        "push_adjustment_time_s": stats(deltas),
        "push_success_rate": rate(pushed) if pushed else None,
        "push_tolerance_n": tolerance,
        "push_tolerance_rel": None,
        "actuator_energy_j": per_episode(actuator_energy_j),
        "peak_hip_torque_nm": per_episode(peak_hip_torque_nm),
        "action_rate_per_s": per_episode(action_rate_per_s),
    }


def table2(runs: list[Run]) -> dict:
    """All runs' rows, ``{"runs": [row, …]}`` like ``shellflip compare --json``.

    ``push_tolerance_rel`` is relative to the first DDPG run's tolerance: 1
    for that run itself (when it has a tolerance), each other tolerance over
    it when it is positive, null otherwise or without a DDPG run.
    """
    rows = [table2_row(r) for r in runs]
    first = next((i for i, r in enumerate(rows) if r["controller"] == "ddpg"), None)
    if first is not None:
        ddpg = rows[first]["push_tolerance_n"]
        for j, row in enumerate(rows):
            tol = row["push_tolerance_n"]
            if tol is not None and j == first:
                row["push_tolerance_rel"] = 1.0
            elif tol is not None and ddpg is not None and ddpg > 0:
                row["push_tolerance_rel"] = tol / ddpg
    return {"runs": rows}


def format_table(runs: list[Run], rows: list[dict]) -> str:
    """Table 2 as text: one column per run, then the paper's PID, LQR and DDPG columns."""

    def stat(s: dict | None, unit: str) -> str:
        return "—" if s is None else f"{s['median']:.2f}{unit} ({s['mean']:.2f}/{s['p90']:.2f})"

    def num(v: float | None, fmt: str) -> str:
        return "—" if v is None else format(v, fmt)

    def worst(w: dict | None) -> str:
        if w is None:
            return "not measured"
        sign = "+" if w["direction"] > 0 else "−"
        s = w["search"]
        return (f"{w['force_n']:.1f} N ({sign}y at {w['time_s']:.2f} s; "
                f"every {s['step_s']:g} s, {s['resolution_n']:g} N)")

    lines = [
        ("", [r.label() for r in runs], [f"paper {c}" for c in PAPER]),
        ("task", [r["task"] for r in rows], [""] * 3),
        ("episodes (unpushed)", [str(r["episodes"]) for r in rows], [""] * 3),
        ("success rate", [f"{100 * r['success_rate']:.0f} %" for r in rows], [""] * 3),
        ("unstable episodes", [str(r["unstable_episodes"]) for r in rows], [""] * 3),
        ("adjustment time", [stat(r["adjustment_time_s"], " s") for r in rows],
         [f"{p[0]:g} s" for p in PAPER.values()]),
        ("swing periods", [stat(r["swing_periods"], "") for r in rows],
         [f"{p[1]:g}" for p in PAPER.values()]),
        ("push adjustment time", [stat(r["push_adjustment_time_s"], " s") for r in rows],
         [f"{p[2]:g} s" for p in PAPER.values()]),
        ("success rate, pushed",
         [num(None if r["push_success_rate"] is None else 100 * r["push_success_rate"], ".0f")
          + ("" if r["push_success_rate"] is None else " %") for r in rows], [""] * 3),
        ("push tolerance", [num(r["push_tolerance_n"], ".1f") + ("" if r["push_tolerance_n"] is None else " N")
                            for r in rows], [""] * 3),
        ("push tolerance / DDPG's", [num(r["push_tolerance_rel"], ".2f") for r in rows],
         [f"{p[3]:g}" for p in PAPER.values()]),
        ("actuator energy", [stat(r["actuator_energy_j"], " J") for r in rows], [""] * 3),
        ("peak hip torque", [stat(r["peak_hip_torque_nm"], " N·m") for r in rows], [""] * 3),
        ("action rate", [stat(r["action_rate_per_s"], " /s") for r in rows], [""] * 3),
        ("worst-case tolerance", [worst(r.get("worst_tolerance")) for r in rows], [""] * 3),
    ]
    cells = [[name, *ours, *paper] for name, ours, paper in lines]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cells[0]))]
    out = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells]
    out.insert(1, "-" * len(out[0]))
    out.append("times: median (mean/p90); — = nothing to measure")
    return "\n".join(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RUN.mcap", help="eval logs written by shellflip eval --log")
    parser.add_argument("--json", action="store_true", help="print {\"runs\": [row, …]} like shellflip compare --json")
    args = parser.parse_args()
    runs = read_runs(args.runs)
    result = table2(runs)
    if args.json:
        print(json.dumps(result))
    else:
        print(format_table(runs, result["runs"]))
    return 0


if __name__ == "__main__":
    run_cli(main)
