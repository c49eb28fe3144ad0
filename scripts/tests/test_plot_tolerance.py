"""plot_tolerance.py: the worst-case figure from eval's logs or JSON rows, and its one-line errors."""

from __future__ import annotations

import json

from conftest import script

import plot_tolerance


def _row(tmp_path, name, weak_t, weak_n):
    curve = [{"t_s": 0.25 * k, "positive_n": 300.0, "negative_n": weak_n if 0.25 * k == weak_t else 280.0}
             for k in range(12)]
    row = {"controller": name, "worst_tolerance": {"force_n": weak_n, "time_s": weak_t, "direction": -1.0,
                                                   "curve": curve}}
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(row) + "\n")
    return path


def test_one_line_per_controller_and_the_worst_marked(tmp_path):
    rows = [plot_tolerance.read_row(_row(tmp_path, "pid", 1.0, 90.0)),
            plot_tolerance.read_row(_row(tmp_path, "bangbang", 2.5, 40.0))]
    fig = plot_tolerance.plot(rows)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["pid", "bangbang"]
    lines, marks = ax.lines[0::2], ax.lines[1::2]
    x, y = lines[1].get_data()
    assert list(x) == [0.25 * k for k in range(12)]
    assert min(y) == 40.0 and x[list(y).index(40.0)] == 2.5
    assert [tuple(m.get_data()[0]) for m in marks] == [(1.0,), (2.5,)]


def test_a_coarse_search_is_named_in_the_legend(tmp_path):
    row = plot_tolerance.read_row(_row(tmp_path, "mpc", 1.0, 50.0))
    assert plot_tolerance.label(row) == "mpc"  # no settings recorded: the name alone
    row["worst_tolerance"]["search"] = {"step_s": 0.25, "resolution_n": 5.0, "max_n": 1000.0}
    assert plot_tolerance.label(row) == "mpc"
    row["worst_tolerance"]["search"] = {"step_s": 1.0, "resolution_n": 50.0, "max_n": 1000.0}
    assert plot_tolerance.label(row) == "mpc (every 1 s, 50 N)"


def test_script_writes_a_png(tmp_path):
    out = tmp_path / "tol.png"
    script("plot_tolerance.py", _row(tmp_path, "energy", 0.5, 10.0), "--out", out, "--dpi", "40")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 3_000


def test_rows_without_a_curve_are_refused_in_one_line(tmp_path):
    plain = tmp_path / "plain.json"
    plain.write_text(json.dumps({"controller": "pid", "push_tolerance_n": 3.0}))
    junk = tmp_path / "junk.json"
    junk.write_text("not json")
    cases = [(plain, "no worst-case curve"), (junk, "not the JSON"), (tmp_path / "gone.json", "no such file")]
    for path, needle in cases:
        proc = script("plot_tolerance.py", path, "--out", tmp_path / "x.png", check=False)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith("error: ") and needle in proc.stderr and len(proc.stderr.splitlines()) == 1
        assert not (tmp_path / "x.png").exists()


def test_an_eval_log_gives_the_row_eval_printed(tmp_path, worst_log, swing_log):
    path, row = worst_log
    from_log = plot_tolerance.read_row(path)
    assert from_log == {"controller": "bangbang", "worst_tolerance": row["worst_tolerance"]}
    out = tmp_path / "from-log.png"
    script("plot_tolerance.py", path, "--out", out, "--dpi", "40")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # A log of an eval without --tolerance worst has no curve: refused in one line.
    proc = script("plot_tolerance.py", swing_log, "--out", tmp_path / "x.png", check=False)
    assert proc.returncode == 2 and "no worst-case curve" in proc.stderr, proc.stderr
    assert not (tmp_path / "x.png").exists()
