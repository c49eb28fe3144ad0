"""table2.py: the metrics' definitions, and agreement with `shellflip compare` on a real log."""

from __future__ import annotations

import json
import math

import numpy as np
from conftest import ROOT, run, script
from synthlog import SynthEpisode, write_log

import table2
from shellflip_mcap import read_run


def _sine_episode(seed, phi, since, push=None, n=1000, dt=0.02):
    """Like `metrics.rs`'s test traces: φ(t) plus chatter sampled at 50 Hz, φ̇ its derivative."""
    t = np.arange(n) * dt
    obs = np.zeros((n, 7))
    # Leg chatter, as in the Rust test: must not count as rocking.
    obs[:, 4] = phi(t) + 0.003 * np.sin(2.0 * 2 * np.pi * 3.0 * t)
    obs[:, 5] = np.gradient(obs[:, 4], dt)
    end = "recovered" if since is not None else "truncated"
    return SynthEpisode(seed=seed, obs=obs, action=np.zeros(n), reward=np.zeros(n), end=end, since=since, push=push)


def test_metrics_match_the_rust_unit_tests(tmp_path):
    grow = lambda t: 0.1 * t * np.sin(np.pi * t)  # noqa: E731
    decay = lambda t: 0.5 * np.exp(-0.1 * t) * np.sin(np.pi * t)  # noqa: E731
    push = {"force_n": 10.0, "start_s": 1.0, "duration_s": 0.2}
    eps = [
        _sine_episode(1, grow, 12.0),
        _sine_episode(2, decay, None),
        _sine_episode(1, grow, 12.5, push),
    ]
    r = read_run(write_log(tmp_path / "sine.mcap", "x", eps, edge_angle=1.0))
    assert table2.swing_periods(r.episodes[0], 1.0) == 5.0
    assert table2.swing_periods(r.episodes[1], 1.0) is None
    assert table2.adjustment_time_s(r.episodes[0]) == 12.0
    row = table2.table2([r])["runs"][0]
    assert row["episodes"] == 2 and row["success_rate"] == 0.5 and row["push_success_rate"] == 1.0
    assert row["swing_periods"] == {"median": 5.0, "mean": 5.0, "p90": 5.0}
    assert row["push_adjustment_time_s"]["median"] == 0.5
    assert row["unstable_episodes"] == 0 and row["push_tolerance_n"] is None


def test_tolerance_relative_to_the_first_ddpg_run(tmp_path):
    ep = [_sine_episode(1, lambda t: 0.0 * t, None)]
    runs = [read_run(write_log(tmp_path / f"{c}{i}.mcap", c, ep, push_tolerance_n=tol))
            for i, (c, tol) in enumerate([("pid", 5.0), ("ddpg", 20.0), ("ddpg", 40.0), ("lqr", None)])]
    rows = table2.table2(runs)["runs"]
    assert [r["push_tolerance_n"] for r in rows] == [5.0, 20.0, 40.0, None]
    assert [r["push_tolerance_rel"] for r in rows] == [0.25, 1.0, 2.0, None]
    alone = table2.table2(runs[:1])["runs"][0]
    assert alone["push_tolerance_rel"] is None


def test_stats_are_numpys_linear_percentiles():
    assert table2.stats([]) is None
    s = table2.stats([4.0, 1.0, 3.0, 2.0])
    assert s["median"] == 2.5 and s["mean"] == 2.5 and math.isclose(s["p90"], 3.7, abs_tol=1e-12)
    v = list(np.random.default_rng(0).uniform(0, 20, size=37))
    s = table2.stats(v)
    assert math.isclose(s["median"], np.percentile(v, 50), rel_tol=1e-15)
    assert math.isclose(s["p90"], np.percentile(v, 90), rel_tol=1e-15)
    assert math.isclose(s["mean"], np.mean(v), rel_tol=1e-15)


def _close(a, b, path="row"):
    """Asserts two JSON values are equal, floats to 1e-12."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert b is not None and math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def test_table2_matches_shellflip_compare(shellflip, swing_log):
    ours = json.loads(script("table2.py", swing_log, swing_log, "--json").stdout)
    theirs = json.loads(run([shellflip, "compare", swing_log, swing_log, "--json"]).stdout)
    _close(ours, theirs)
    row = ours["runs"][0]
    assert row["controller"] == "swing" and row["episodes"] == 4 and row["push_success_rate"] is not None
    assert row["adjustment_time_s"] is not None, "the scripted swing should recover"


def test_text_table_has_one_column_per_run_and_the_paper(swing_log):
    out = script("table2.py", swing_log).stdout
    header = out.splitlines()[0]
    assert header.split()[0] == "swing"
    for c in ("paper pid", "paper lqr", "paper ddpg"):
        assert c in header
    assert "adjustment time" in out and "2.25 s" in out


def test_table2_matches_compare_on_a_randomized_log(shellflip, tmp_path):
    """The task field and the effort rows (energy, peak torque, action rate) agree too."""
    log = tmp_path / "energy.mcap"
    run([shellflip, "eval", ROOT / "mjcf" / "robot.xml", "--controller", "energy", "--task", "randomized",
         "--episodes", 3, "--log", log, "--json"])
    ours = json.loads(script("table2.py", log, "--json").stdout)
    theirs = json.loads(run([shellflip, "compare", log, "--json"]).stdout)
    _close(ours, theirs)
    row = ours["runs"][0]
    assert row["task"] == "randomized"
    assert row["actuator_energy_j"]["median"] > 0 and row["action_rate_per_s"]["median"] > 0
    assert "actuator energy" in script("table2.py", log).stdout


def test_table2_matches_compare_on_a_terrain_log(shellflip, tmp_path):
    """The rows of each kind of ground agree too."""
    log = tmp_path / "bangbang.mcap"
    run([shellflip, "eval", ROOT / "mjcf" / "robot.xml", "--controller", "bangbang", "--task", "terrain",
         "--episodes", 6, "--seed", 2, "--threads", 1, "--log", log, "--json"])
    ours = json.loads(script("table2.py", log, "--json").stdout)
    theirs = json.loads(run([shellflip, "compare", log, "--json"]).stdout)
    _close(ours, theirs)
    row = ours["runs"][0]
    assert row["task"] == "terrain"
    assert sum(r["episodes"] for r in row["by_terrain"].values()) == 6


def test_worst_case_from_a_real_log_equals_eval_and_compare(shellflip, worst_log):
    path, row = worst_log
    assert row["worst_tolerance"]["search"] == {"step_s": 100.0, "resolution_n": 500.0, "max_n": 1000.0}
    # Read back exactly (JSON floats round-trip), as `eval --json` printed it.
    assert read_run(path).worst_tolerance == row["worst_tolerance"]
    ours = json.loads(script("table2.py", path, "--json").stdout)
    theirs = json.loads(run([shellflip, "compare", path, "--json"]).stdout)
    _close(ours, theirs)
    assert ours["runs"][0]["worst_tolerance"] == row["worst_tolerance"]
    w = row["worst_tolerance"]
    sign = "+" if w["direction"] > 0 else "−"
    cell = f"{w['force_n']:.1f} N ({sign}y at {w['time_s']:.2f} s; every 100 s, 500 N)"
    assert cell in script("table2.py", path).stdout


def test_a_log_without_the_worst_case_says_not_measured(tmp_path, swing_log):
    # Older logs (and runs without --tolerance worst) have no worst_tolerance key.
    ep = [_sine_episode(1, lambda t: 0.0 * t, None)]
    old = read_run(write_log(tmp_path / "old.mcap", "pid", ep, push_tolerance_n=5.0))
    assert old.worst_tolerance is None and old.push_tolerance_n == 5.0
    assert "worst_tolerance" not in table2.table2([old])["runs"][0]
    out = script("table2.py", swing_log).stdout
    assert "worst-case tolerance" in out and "not measured" in out
