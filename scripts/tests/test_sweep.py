"""sweep.py on a local Ray with the real binary: two tiny seeds, a killed task, a rerun."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT, SCRIPTS, script

#: A run of a few seconds: small networks, short warm-up, frequent validation.
TINY = ["--steps", "1500", "--set", "warmup-steps=500", "--set", "eval-every=500",
        "--set", "eval-episodes=2", "--set", "batch-size=32", "--set", "actor-hidden=16,16",
        "--set", "critic-hidden=16,16", "--set", "reference-episodes=1"]
MJCF = ROOT / "mjcf" / "robot.xml"


def _train_pid(run_dir: Path) -> int | None:
    """The pid of the `shellflip train` process writing into `run_dir`, if one runs."""
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            cmd = (p / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"train" in cmd and str(run_dir).encode() in cmd:
            return int(p.name)
    return None


def test_sweep_kill_and_rerun(shellflip, tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, str(SCRIPTS / "sweep.py"), str(MJCF), "--seeds", "0-1", "--out",
           str(out), "--binary", str(shellflip), *TINY]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Kill seed 1's training once it has written its first checkpoint.
    victim = (out / "seed_1").resolve()
    killed = False
    deadline = time.monotonic() + 600
    while proc.poll() is None and time.monotonic() < deadline:
        pid = _train_pid(victim)
        if pid is not None and (victim / "checkpoint.bin").is_file():
            os.kill(pid, signal.SIGKILL)
            killed = True
            break
        time.sleep(0.05)
    stdout, stderr = proc.communicate(timeout=600)
    assert killed, f"seed 1 never ran: {stderr}"
    assert proc.returncode == 1, stderr
    report = json.loads((out / "sweep.json").read_text())
    assert report["failed"] == {"1": "killed by signal 9"}
    assert "0" in report["runs"] and "1" not in report["runs"]
    assert "seed 1 FAILED: killed by signal 9" in (out / "sweep.md").read_text()
    assert "killed by signal 9" in stdout
    assert not (out / "seed_1" / "eval.json").exists()
    eval0 = (out / "seed_0" / "eval.json").read_bytes()

    # The rerun skips seed 0 and continues seed 1 from its checkpoint.
    again = script("sweep.py", MJCF, "--seeds", "0-1", "--out", out, "--binary", shellflip, *TINY)
    assert "seed 0: finished before, skipped" in again.stderr
    assert (out / "seed_0" / "eval.json").read_bytes() == eval0
    report = json.loads((out / "sweep.json").read_text())
    assert report["failed"] == {}
    assert sorted(report["runs"]) == ["0", "1"]
    for s in ("0", "1"):
        run = report["runs"][s]
        ev = json.loads((out / f"seed_{s}" / "eval.json").read_text())
        assert run["success_rate"] == ev["success_rate"]
        assert run["episodes"] == 100
        steps = [v["env_steps"] for v in run["validations"]]
        assert steps and steps == sorted(steps) and steps[0] >= 500
        assert run["train_wall_s"] > 0
    assert report["tasks"]["0"]["returncode"] == 0 and report["tasks"]["1"]["returncode"] == 0
    agg = report["aggregate"]
    assert agg["seeds"] == 2
    lo, hi = agg["median_adjustment_s"]["iqm"]["ci95"]
    assert lo <= agg["median_adjustment_s"]["iqm"]["estimate"] <= hi
    table = (out / "sweep.md").read_text().splitlines()
    assert table[0].startswith("| seed | recovered (final)")
    assert [ln.split("|")[1].strip() for ln in table[2:4]] == ["0", "1"]
    assert all(ln.rstrip().endswith("| finished |") for ln in table[2:4])
    png = (out / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_sweep_aggregates_are_rliable_iqm_with_a_bootstrap_interval():
    import sweep

    runs = {s: {"success_rate": 1.0, "median_adjustment_s": t, "solved_at_env_steps": 10_000}
            for s, t in enumerate([4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5])}
    runs[8] = {"success_rate": 0.0, "median_adjustment_s": None, "solved_at_env_steps": None}
    agg = sweep.aggregates(runs)
    t = agg["median_adjustment_s"]
    # IQM of 8 values + one at the 20 s limit: the middle half of 9 sorted scores
    # (rliable trims 25 % from each end: scipy's trim_mean).
    from scipy.stats import trim_mean
    scores = [4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 20.0]
    assert t["iqm"]["estimate"] == pytest.approx(trim_mean(scores, 0.25))
    lo, hi = t["iqm"]["ci95"]
    assert lo < t["iqm"]["estimate"] < hi and hi - lo > 0.3
    assert t["worst"] == {"seed": 8, "value": 20.0}
    assert t["scored_as_time_limit"] == [8]
    assert agg["seeds_at_least_95_percent"] == 8
    assert agg["time_to_solve_env_steps"]["unsolved_seeds"] == [8]
    # Same input, same interval.
    assert sweep.aggregates(runs) == agg


@pytest.mark.parametrize("args,words", [
    (["--seeds", "5-2"], ["--seeds", "empty range"]),
    (["--seeds", "a"], ["--seeds"]),
    (["--set", "noise-std"], ["--set", "FLAG=VALUE"]),
    (["--set", "seed=3"], ["seed"]),
    (["--steps", "0"], ["--steps"]),
    # Refused before any range is expanded (no memory spent on it).
    (["--seeds", "0-999999999"], ["--seeds", "more than 10000"]),
    # Refused at once, not retried by Ray for minutes.
    (["--address", "127.0.0.1:1"], ["--address 127.0.0.1:1", "no Ray cluster answers"]),
])
def test_sweep_bad_input_is_one_line(tmp_path, args, words):
    proc = script("sweep.py", MJCF, "--out", tmp_path / "s", *args, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0]


def test_sweep_refuses_a_finished_run_of_another_configuration(shellflip, tmp_path):
    run_dir = tmp_path / "s" / "seed_0"
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"hyper": {"steps": 250000}}))
    (run_dir / "eval.json").write_text("{}")
    (run_dir / "validation.json").write_text("{}")
    proc = script("sweep.py", MJCF, "--seeds", "0", "--out", tmp_path / "s", "--steps", "1000",
                  "--binary", shellflip, check=False)
    assert proc.returncode == 2 and "steps=250000, not 1000" in proc.stderr, proc.stderr


def test_sweep_out_naming_a_file_is_one_line(tmp_path):
    f = tmp_path / "f"
    f.write_text("kept")
    proc = script("sweep.py", MJCF, "--out", f, "--seeds", "0", check=False)
    assert proc.returncode == 2 and proc.stderr.strip() == f"error: --out {f}: not a directory"
    assert f.read_text() == "kept"


def test_sweep_reads_every_train_flag_back_and_passes_values_as_one_argument(tmp_path):
    """A run's top-level settings (final_episodes) are hyperparameters too when
    rerunning; `--set gamma=-1` reaches train as one argument, `--gamma=-1`."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import sweep
    run_dir = tmp_path / "seed_0"
    run_dir.mkdir()
    (run_dir / "config.json").write_text(json.dumps(
        {"seed": 0, "final_episodes": 5, "hyper": {"gamma": 0.99}, "schedule": {"steps": 1000}}))
    sweep.check_config(run_dir, [("final-episodes", "5"), ("gamma", "0.99"), ("steps", "1000")])
    with pytest.raises(sweep.BadInput, match="final-episodes=5, not 7"):
        sweep.check_config(run_dir, [("final-episodes", "7")])
    cmd = sweep.train_command(Path("b"), Path("m.xml"), 0, run_dir, [("gamma", "-1")], False)
    assert cmd[-1] == "--gamma=-1" and "-1" not in cmd
