#!/usr/bin/env python3
"""Seed sweeps of `shellflip train` on Ray: one task per seed, then the across-seed summary.

    sweep.py MJCF --seeds 0-9 [--steps N] [--set FLAG=VALUE ...] [--address ADDR] [--out DIR]

Each seed S is a Ray task that runs `shellflip train MJCF --seed S --out OUT/seed_S` (one CPU,
one torch thread). A local Ray on this machine is started by default (one task per core); with
`--address` the tasks go to an existing Ray cluster, where every node needs the same binary at
the same path (`--binary`), the MJCF at the same path, and OUT on a file system all nodes share
(docs/ddpg.md, "Seed sweeps").

A seed whose directory holds a finished run (eval.json and validation.json) is not run again;
one holding an interrupted run (a checkpoint, no eval.json) is continued with `--resume`; one
holding a run killed before its first checkpoint is moved aside to `seed_S.incomplete-N` and
started afresh. A finished run trained with other hyperparameters than asked for is an error.

Writes, into OUT:
  sweep.json  per seed: status, final evaluation (eval.json), validation history, restarts,
              time to solve, wall time; across seeds: success, IQM of the median adjustment
              times with a 95 % stratified-bootstrap interval (rliable), median, worst seed;
              every failed or killed task with its reason
  sweep.md    the per-seed table and the aggregates, as Markdown
  sweep.png   validation success and median adjustment time vs env steps: the median across
              seeds with a 25-75 % band
Exit status: 0 if every seed finished, 1 if a task failed or was killed, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: A seed that recovers nothing scores the episode's time limit (s) as its adjustment time.
TIME_LIMIT_S = 20.0
#: Validation success from which a run counts as solved (the same as `train::SOLVED`).
SOLVED = 0.95
#: Bootstrap resamples of the interval estimates, and their seed (same input, same interval).
BOOTSTRAP_REPS = 5000
BOOTSTRAP_SEED = 0
#: Most seeds of one sweep (a range is checked before it is expanded).
MAX_SEEDS = 10_000
#: Seconds to wait for a Ray cluster's address to answer before giving up.
CONNECT_TIMEOUT_S = 5.0


class BadInput(Exception):
    """Bad command-line input or files: reported as one `error: ...` line, exit 2."""


def parse_seeds(text: str) -> list[int]:
    """`0-9`, `0,2,5-7` or `3` as a sorted list of distinct non-negative seeds."""
    seeds: set[int] = set()
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise BadInput(f"--seeds: cannot read {part!r} (use e.g. 0-9 or 0,2,5-7)")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise BadInput(f"--seeds: empty range {part.strip()!r}")
        if hi >= 2**64:
            raise BadInput(f"--seeds: {hi} is not a seed (at most 2^64 - 1)")
        if len(seeds) + (hi - lo + 1) > MAX_SEEDS:
            raise BadInput(f"--seeds: more than {MAX_SEEDS} seeds in one sweep")
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def parse_sets(items: list[str]) -> list[tuple[str, str]]:
    """`--set FLAG=VALUE` items as (flag, value) pairs, flag without dashes."""
    out = []
    for item in items:
        flag, sep, value = item.partition("=")
        flag = flag.strip().lstrip("-")
        if not sep or not re.fullmatch(r"[a-z][a-z0-9-]*", flag) or value == "":
            raise BadInput(f"--set: expected FLAG=VALUE such as noise-std=0.3, got {item!r}")
        if flag in ("seed", "out", "resume", "threads"):
            raise BadInput(f"--set: {flag} is set by the sweep itself")
        out.append((flag, value))
    return out


def same_value(recorded, asked: str) -> bool:
    """Whether a hyperparameter in config.json equals the value given on the command line."""
    if isinstance(recorded, list):
        return [str(v) for v in recorded] == [v.strip() for v in asked.split(",")]
    if isinstance(recorded, bool):
        return str(recorded).lower() == asked.lower()
    try:
        return float(recorded) == float(asked)
    except (TypeError, ValueError):
        return str(recorded) == asked


def run_state(run_dir: Path) -> str:
    """`finished`, `interrupted` (resumable), `incomplete` (no checkpoint) or `new`."""
    if (run_dir / "eval.json").is_file() and (run_dir / "validation.json").is_file():
        return "finished"
    if (run_dir / "checkpoint.bin").is_file() and (run_dir / "config.json").is_file():
        return "interrupted"
    if run_dir.exists():
        return "incomplete"
    return "new"


def run_settings(run_dir: Path) -> dict:
    """The `train` settings of the run in `run_dir`: its config.json's learner
    hyperparameters (`hyper`), schedule (`schedule`; inside `hyper` in runs
    of earlier versions) and the run's own flags at the top (`final_episodes`,
    ...) in one dict, keyed by flag name with `_`."""
    config = json.loads((run_dir / "config.json").read_text())
    top = {k: v for k, v in config.items() if not isinstance(v, (dict, list))}
    return {**top, **config["hyper"], **config.get("schedule", {})}


def check_config(run_dir: Path, sets: list[tuple[str, str]]) -> None:
    """Fails if the run in `run_dir` was made with other hyperparameters than `sets`."""
    try:
        hyper = run_settings(run_dir)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise BadInput(f"{run_dir}/config.json: unreadable ({e})") from None
    for flag, value in sets:
        key = flag.replace("-", "_")
        if key not in hyper:
            raise BadInput(f"--set {flag}: not a hyperparameter of the run in {run_dir}")
        if not same_value(hyper[key], value):
            raise BadInput(
                f"{run_dir} holds a run with {flag}={hyper[key]}, not {value}: "
                "use another --out for another configuration"
            )


def train_command(binary: Path, mjcf: Path, seed: int, run_dir: Path,
                  sets: list[tuple[str, str]], resume: bool) -> list[str]:
    """The `shellflip train` command of one seed (a new run or a resumed one)."""
    if resume:
        return [str(binary), "train", str(mjcf), "--resume", str(run_dir)]
    cmd = [str(binary), "train", str(mjcf), "--seed", str(seed), "--out", str(run_dir),
           "--threads", "1"]
    for flag, value in sets:
        # One argument: a value such as -1 is not read as a flag of its own.
        cmd.append(f"--{flag}={value}")
    return cmd


def run_training(cmd: list[str], log_path: str) -> dict:
    """Runs one training (inside a Ray task): its exit status, wall time and last error line."""
    start = time.time()
    with open(log_path, "ab") as log:
        proc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    wall = time.time() - start
    tail = ""
    try:
        lines = Path(log_path).read_text(errors="replace").replace("\r", "\n").splitlines()
        errors = [ln for ln in lines if ln.startswith("error:")]
        tail = errors[-1] if errors else (lines[-1] if lines else "")
    except OSError:
        pass
    return {"returncode": proc.returncode, "wall_s": wall, "last_line": tail,
            "node": os.uname().nodename}


def failure_reason(result: dict) -> str:
    """A task's exit status in words."""
    rc = result["returncode"]
    if rc < 0:
        return f"killed by signal {-rc}"
    return f"exited {rc}: {result['last_line']}".rstrip(": ")


def check_address(address: str) -> None:
    """Fails at once if `address` (HOST:PORT of a Ray cluster) does not answer
    within CONNECT_TIMEOUT_S, instead of Ray retrying it for minutes."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        return  # `auto`, `ray://…`: Ray's own forms, left to Ray
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except (OSError, ValueError) as e:
        raise BadInput(f"--address {address}: no Ray cluster answers there ({e})") from None


def launch(tasks: list[tuple[int, list[str], Path]], address: str | None) -> dict[int, dict]:
    """Runs the trainings as Ray tasks (one CPU each); returns each seed's result or failure.
    Interrupted (Ctrl-C), it returns the results so far; the unfinished seeds stay resumable."""
    import ray

    warnings.filterwarnings("ignore", category=FutureWarning)
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=os.cpu_count() or 1, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    remote = ray.remote(num_cpus=1, max_retries=0)(run_training)
    env = {"env_vars": {"OMP_NUM_THREADS": "1"}}
    pending = {remote.options(runtime_env=env).remote(cmd, str(log)): seed
               for seed, cmd, log in tasks}
    results: dict[int, dict] = {}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                seed = pending.pop(ref)
                try:
                    results[seed] = ray.get(ref)
                except ray.exceptions.RayError as e:
                    first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                    results[seed] = {"returncode": None, "wall_s": None,
                                     "last_line": f"Ray task lost: {first}", "node": None}
                print(f"sweep: seed {seed}: {describe(results[seed])}", file=sys.stderr)
    except KeyboardInterrupt:
        for seed in pending.values():
            results[seed] = {"returncode": None, "wall_s": None,
                             "last_line": "interrupted (resumable: run the sweep again)",
                             "node": None}
        print("sweep: interrupted; the summary holds the seeds finished so far", file=sys.stderr)
    finally:
        ray.shutdown()
    return results


def describe(result: dict) -> str:
    """One task's outcome for the progress lines."""
    if result["returncode"] == 0:
        return f"finished in {result['wall_s']:.0f} s"
    if result["returncode"] is None:
        return result["last_line"]
    return failure_reason(result)


def load_run(run_dir: Path) -> dict:
    """A finished run's eval.json and validation.json as one record."""
    ev = json.loads((run_dir / "eval.json").read_text())
    val = json.loads((run_dir / "validation.json").read_text())
    adj = ev.get("adjustment_time_s")
    return {
        "success_rate": ev["success_rate"],
        "median_adjustment_s": adj["median"] if adj else None,
        "unstable_episodes": ev.get("unstable_episodes"),
        "episodes": ev["episodes"],
        "solved_at_env_steps": val.get("solved_at_env_steps"),
        "solved_at_wall_s": val.get("solved_at_wall_s"),
        "train_wall_s": val.get("wall_s"),
        "restarts": val.get("restarts", []),
        "validations": val.get("validations", []),
    }


def interval(values: list[float], aggregate: str) -> dict:
    """Point estimate and 95 % stratified-bootstrap interval (rliable) across seeds."""
    import numpy as np
    from rliable import library as rly
    from rliable import metrics

    funcs = {"iqm": metrics.aggregate_iqm, "median": metrics.aggregate_median,
             "mean": metrics.aggregate_mean}
    scores = np.asarray(values, dtype=float).reshape(-1, 1)  # (runs, tasks): one task
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # arch's bootstrap draws from numpy's global state as well as from random_state.
        np.random.seed(BOOTSTRAP_SEED)
        point, ci = rly.get_interval_estimates(
            {"x": scores}, lambda s: np.array([funcs[aggregate](s)]), reps=BOOTSTRAP_REPS,
            random_state=np.random.RandomState(BOOTSTRAP_SEED))
    return {"estimate": float(point["x"][0]), "ci95": [float(ci["x"][0][0]), float(ci["x"][1][0])]}


def aggregates(runs: dict[int, dict]) -> dict:
    """Across-seed figures of the finished runs."""
    import numpy as np

    seeds = sorted(runs)
    if not seeds:
        return {"seeds": 0}
    success = [runs[s]["success_rate"] for s in seeds]
    # A seed that recovered nothing scores the time limit: the worst possible.
    times = [runs[s]["median_adjustment_s"] if runs[s]["median_adjustment_s"] is not None
             else TIME_LIMIT_S for s in seeds]
    worst = int(np.argmax(times))
    solved = [runs[s]["solved_at_env_steps"] for s in seeds]
    out = {
        "seeds": len(seeds),
        "seeds_at_least_95_percent": sum(1 for v in success if v >= 0.95),
        "success_rate": {"median": float(np.median(success)), "min": float(min(success)),
                         "iqm": interval(success, "iqm")},
        "median_adjustment_s": {
            "iqm": interval(times, "iqm"),
            "median": float(np.median(times)),
            "worst": {"seed": seeds[worst], "value": times[worst]},
            "scored_as_time_limit": [s for s in seeds if runs[s]["median_adjustment_s"] is None],
        },
        "time_to_solve_env_steps": {
            "median": float(np.median([v for v in solved if v is not None]))
            if any(v is not None for v in solved) else None,
            "unsolved_seeds": [s for s, v in zip(seeds, solved) if v is None],
        },
    }
    return out


def fmt(v, spec: str, none: str = "-") -> str:
    """`v` formatted with `spec`, or `none`."""
    return none if v is None else format(v, spec)


def table(report: dict) -> str:
    """sweep.md: per-seed rows, then the aggregates."""
    lines = [
        "| seed | recovered (final) | median adjustment (s) | restarts | solved at (env steps) "
        "| solved at (wall min) | wall (min) | status |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in report["seeds"]:
        key = str(s)
        run = report["runs"].get(key)
        failed = report["failed"].get(key)
        if run is None:
            lines.append(f"| {s} | - | - | - | - | - | - | {failed or 'not run'} |")
            continue
        wall = run.get("train_wall_s")
        lines.append(
            f"| {s} | {100 * run['success_rate']:.0f} % | {fmt(run['median_adjustment_s'], '.2f')} "
            f"| {len(run['restarts'])} | {fmt(run['solved_at_env_steps'], ',')} "
            f"| {fmt(None if run['solved_at_wall_s'] is None else run['solved_at_wall_s'] / 60, '.1f')} "
            f"| {fmt(None if wall is None else wall / 60, '.1f')} | finished |")
    agg = report["aggregate"]
    if agg.get("seeds"):
        t = agg["median_adjustment_s"]
        lines += [
            "",
            f"- seeds finished: {agg['seeds']} of {len(report['seeds'])}; "
            f"≥ 95 % recovered: {agg['seeds_at_least_95_percent']}",
            f"- IQM of the median adjustment times: {t['iqm']['estimate']:.2f} s "
            f"(95 % stratified-bootstrap CI {t['iqm']['ci95'][0]:.2f}–{t['iqm']['ci95'][1]:.2f} s); "
            f"median {t['median']:.2f} s; worst seed {t['worst']['seed']}: {t['worst']['value']:.2f} s",
            f"- success: median {100 * agg['success_rate']['median']:.0f} %, "
            f"worst {100 * agg['success_rate']['min']:.0f} %, IQM "
            f"{100 * agg['success_rate']['iqm']['estimate']:.1f} % (CI "
            f"{100 * agg['success_rate']['iqm']['ci95'][0]:.1f}–"
            f"{100 * agg['success_rate']['iqm']['ci95'][1]:.1f} %)",
        ]
        if t["scored_as_time_limit"]:
            lines.append(f"- seeds that recovered nothing, scored {TIME_LIMIT_S:.0f} s: "
                         f"{t['scored_as_time_limit']}")
    for s, why in sorted(report["failed"].items(), key=lambda kv: int(kv[0])):
        lines.append(f"- seed {s} FAILED: {why}")
    return "\n".join(lines) + "\n"


def figure(runs: dict[int, dict], path: Path, eval_every: int) -> None:
    """sweep.png: validation success and median adjustment time vs env steps across seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    # Validations fall at the first episode end past each multiple of eval_every: bin by it.
    bins = sorted({v["env_steps"] // eval_every for r in runs.values() for v in r["validations"]})
    x = np.array(bins, dtype=float) * eval_every
    succ = np.full((len(runs), len(bins)), np.nan)
    med = np.full((len(runs), len(bins)), np.nan)
    for i, r in enumerate(runs.values()):
        for v in r["validations"]:
            j = bins.index(v["env_steps"] // eval_every)
            succ[i, j] = 100 * v["success_rate"]
            med[i, j] = v["median_s"] if v["median_s"] is not None else np.nan
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
        for ax, data, label in ((axes[0], succ, "validation recovered (%)"),
                                (axes[1], med, "median adjustment time (s)")):
            for row in data:
                ax.plot(x, row, color="0.8", lw=0.8)
            lo, mid, hi = (np.nanpercentile(data, q, axis=0) for q in (25, 50, 75))
            ax.fill_between(x, lo, hi, alpha=0.3, label="25–75 % across seeds")
            ax.plot(x, mid, lw=2, label=f"median of {len(runs)} seeds")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[1].set_ylabel("median adjustment time (s)\n(seeds that recovered)")
    axes[0].legend(loc="lower right")
    axes[1].set_xlabel("env steps")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def write_atomic(path: Path, text: str) -> None:
    """Writes `text` to `path` through a temporary file and a rename."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[1:]))
    ap.add_argument("mjcf", type=Path, help="the robot's MJCF file (MJCF.xml)")
    ap.add_argument("--seeds", default="0-9", help="seeds to train, e.g. 0-9 or 0,2,5-7")
    ap.add_argument("--steps", type=int, help="env steps per run (train's --steps)")
    ap.add_argument("--set", action="append", default=[], metavar="FLAG=VALUE",
                    help="another train hyperparameter, e.g. --set noise-std=0.3 (repeatable)")
    ap.add_argument("--address", help="address of a running Ray cluster (default: a local Ray)")
    ap.add_argument("--out", type=Path, default=Path("sweeps") / "default",
                    help="sweep directory: seed_S run directories and the summary files")
    ap.add_argument("--binary", type=Path, default=ROOT / "target" / "release" / "shellflip",
                    help="the shellflip binary (the same path on every node of a cluster)")
    try:
        args = ap.parse_args(argv)
        seeds = parse_seeds(args.seeds)
        sets = parse_sets(args.set)
        if args.address:
            check_address(args.address)
        if args.steps is not None:
            if args.steps < 1:
                raise BadInput("--steps must be at least 1")
            sets = [("steps", str(args.steps))] + [kv for kv in sets if kv[0] != "steps"]
        if not args.mjcf.is_file():
            raise BadInput(f"{args.mjcf}: no such MJCF file")
        if not args.binary.is_file() or not os.access(args.binary, os.X_OK):
            raise BadInput(f"{args.binary}: no shellflip binary (run `cargo build --release`)")
        out = args.out
        if out.exists() and not out.is_dir():
            raise BadInput(f"--out {out}: not a directory")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise BadInput(f"--out {out}: {e.strerror}") from None

        mjcf, binary = args.mjcf.resolve(), args.binary.resolve()
        tasks = []
        for s in seeds:
            run_dir = (out / f"seed_{s}").resolve()
            state = run_state(run_dir)
            if state in ("finished", "interrupted"):
                check_config(run_dir, sets)
            if state == "finished":
                print(f"sweep: seed {s}: finished before, skipped", file=sys.stderr)
                continue
            if state == "incomplete":
                n = 1
                while run_dir.with_name(f"{run_dir.name}.incomplete-{n}").exists():
                    n += 1
                aside = run_dir.with_name(f"{run_dir.name}.incomplete-{n}")
                shutil.move(str(run_dir), str(aside))
                print(f"sweep: seed {s}: no checkpoint in {run_dir}, moved to {aside.name}, "
                      "starting afresh", file=sys.stderr)
            cmd = train_command(binary, mjcf, s, run_dir, sets, state == "interrupted")
            tasks.append((s, cmd, out / f"seed_{s}.log"))
    except BadInput as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    results = launch(tasks, args.address) if tasks else {}
    prev_path = out / "sweep.json"
    previous = {}
    if prev_path.is_file():
        try:
            previous = json.loads(prev_path.read_text())
        except ValueError:
            previous = {}
    runs: dict[int, dict] = {}
    failed: dict[str, str] = {}
    tasks_out: dict[str, dict] = {}
    for s in seeds:
        run_dir = out / f"seed_{s}"
        res = results.get(s)
        if res is not None:
            tasks_out[str(s)] = res
        elif str(s) in previous.get("tasks", {}):
            tasks_out[str(s)] = previous["tasks"][str(s)]
        if res is not None and res["returncode"] != 0:
            failed[str(s)] = failure_reason(res) if res["returncode"] is not None \
                else res["last_line"]
            continue
        if run_state(run_dir) == "finished":
            runs[s] = load_run(run_dir)
        else:
            failed[str(s)] = "no finished run (eval.json missing)"
    eval_every = 10_000
    for s in runs:
        try:
            eval_every = int(run_settings(out / f"seed_{s}")["eval_every"])
            break
        except (OSError, ValueError, KeyError, TypeError):
            pass
    report = {
        "mjcf": str(args.mjcf),
        "set": {k: v for k, v in sets},
        "seeds": seeds,
        "address": args.address,
        "runs": {str(s): r for s, r in runs.items()},
        "failed": failed,
        "tasks": tasks_out,
        "aggregate": aggregates(runs),
        "notes": {
            "time_limit_s": TIME_LIMIT_S,
            "solved": SOLVED,
            "interval": f"rliable, 95 % stratified bootstrap, {BOOTSTRAP_REPS} resamples, "
                        f"RandomState({BOOTSTRAP_SEED})",
        },
    }
    write_atomic(out / "sweep.json", json.dumps(report, indent=2) + "\n")
    write_atomic(out / "sweep.md", table(report))
    if runs:
        figure(runs, out / "sweep.png", eval_every)
    print(table(report), end="")
    return 1 if failed else 0


if __name__ == "__main__":
    # SIGTERM as Ctrl-C: the sweep stops, summarizes and exits.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    sys.exit(main())
