"""randomized_sweep.py and plot_randomized.py on real small data: a sweep of two scripted
controllers, a randomized eval log, the three figures, and the one-line errors."""

from __future__ import annotations

import json

from conftest import ROOT, run, script

import plot_randomized


def test_a_sweep_and_a_log_give_the_three_figures(shellflip, tmp_path):
    sweep = tmp_path / "sweep.json"
    script("randomized_sweep.py", ROOT / "mjcf" / "robot.xml", "--out", sweep, "--controllers", "swing,bangbang",
           "--episodes", 2, "--seed", 5, "--threads", 1, "--slopes=-10,10", "--frictions", "0.3,1.2")
    data = plot_randomized.read_sweep(sweep)
    assert data["episodes"] == 2 and data["seed"] == 5
    assert data["slope_deg"]["values"] == [-10.0, 10.0] and data["friction"]["values"] == [0.3, 1.2]
    for kind in ("slope_deg", "friction"):
        assert set(data[kind]["rows"]) == {"swing", "bangbang"}
        for rows in data[kind]["rows"].values():
            assert all(r["task"] == "randomized" and r["episodes"] == 2 for r in rows)
    ax = plot_randomized.plot_sweep(data, "slope_deg").axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["swing", "bangbang"]
    x, y = ax.lines[0].get_data()
    assert list(x) == [-10.0, 10.0]
    assert list(y) == [100 * r["success_rate"] for r in data["slope_deg"]["rows"]["swing"]]

    log = tmp_path / "swing.mcap"
    run([shellflip, "eval", ROOT / "mjcf" / "robot.xml", "--controller", "swing", "--task", "randomized",
         "--episodes", 3, "--seed", 5, "--threads", 1, "--log", log])
    out = tmp_path / "figs"
    out.mkdir()
    proc = script("plot_randomized.py", "--sweep", sweep, "--logs", log, "--out", out)
    names = sorted(p.name for p in out.iterdir())
    assert names == ["recovery_times_randomized.png", "success_vs_friction.png", "success_vs_slope.png"]
    assert len(proc.stdout.splitlines()) == 3
    for p in out.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax = plot_randomized.plot_times([str(log)]).axes[0]
    assert "randomized" in ax.get_title()


def test_bad_input_is_refused_in_one_line(tmp_path):
    junk = tmp_path / "junk.json"
    junk.write_text("not json")
    half = tmp_path / "half.json"
    half.write_text(json.dumps({"episodes": 1, "seed": 0, "slope_deg": {"values": [0.0], "rows": {}}}))
    cases = [(["--sweep", junk], "not a sweep"), (["--sweep", half], "no friction sweep"),
             (["--sweep", tmp_path / "gone.json"], "no such file"), ([], "give --sweep, --logs or both")]
    for args, needle in cases:
        proc = script("plot_randomized.py", *args, "--out", tmp_path, check=False)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith("error: ") and needle in proc.stderr and len(proc.stderr.splitlines()) == 1
