"""plot_terrain.py on real terrain logs: the grounds read back from the episodes, the two
figures, and the one-line errors."""

from __future__ import annotations

import json

import plot_terrain
import pytest
from conftest import ROOT, run, script

from shellflip_mcap import read_run


@pytest.fixture(scope="module")
def terrain_logs(shellflip, tmp_path_factory) -> list:
    """Eval logs of two scripted controllers on rough ground and stairs, 8 episodes each."""
    d = tmp_path_factory.mktemp("terrain")
    kinds = d / "kinds.json"
    kinds.write_text(json.dumps({"kinds": {"rough": 1, "stones": 0, "stairs": 1, "slope": 0}}))
    logs = []
    for c in ("swing", "bangbang"):
        logs.append(d / f"{c}.mcap")
        run([shellflip, "eval", ROOT / "mjcf" / "robot.xml", "--controller", c, "--terrain", kinds,
             "--episodes", 8, "--seed", 5, "--threads", 1, "--log", logs[-1]])
    return logs


def test_the_grounds_read_back_within_their_ranges(terrain_logs):
    a, b = (read_run(p) for p in terrain_logs)
    kinds = [e.ground["kind"] for e in a.episodes]
    assert set(kinds) == {"rough", "stairs"}
    # The same seeds, the same grounds, whichever controller ran on them.
    assert [e.ground for e in a.episodes] == [e.ground for e in b.episodes]
    for e in a.episodes:
        x = plot_terrain.measure(e.ground)
        # The defaults: roughness 2–10 cm (recomputed here from the waves), rise 10–18 cm.
        lo, hi = (2, 10) if e.ground["kind"] == "rough" else (10, 18)
        assert lo - 1e-6 <= x <= hi + 1e-6, (e.ground["kind"], x)


def test_two_figures_one_line_per_log(terrain_logs, tmp_path):
    proc = script("plot_terrain.py", "--logs", *terrain_logs, "--out", tmp_path, "--bins", 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["success_vs_roughness.png", "success_vs_step_rise.png"]
    assert len(proc.stdout.splitlines()) == 2
    runs = [read_run(p) for p in terrain_logs]
    ax = plot_terrain.plot(runs, "stairs", 2).axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["swing", "bangbang"]
    # One bin: the line is the episodes' own success rate.
    for i, r in enumerate(runs):
        pts = plot_terrain.points(r, "stairs")
        _, y = plot_terrain.plot(runs, "stairs", 1).axes[0].lines[i].get_data()
        assert list(y) == [pytest.approx(100 * sum(t is not None for _, t in pts) / len(pts))]


def test_bad_input_is_refused_in_one_line(swing_log, tmp_path):
    cases = [(["--logs", swing_log], "no terrain episodes"), (["--logs", tmp_path / "gone.mcap"], "no such file"),
             (["--logs", swing_log, "--bins", 0], "--bins")]
    for args, needle in cases:
        proc = script("plot_terrain.py", *args, "--out", tmp_path, check=False)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith("error: ") and needle in proc.stderr and len(proc.stderr.splitlines()) == 1
