"""plot_runs.py: the figures exist and hold what they should (checked on matplotlib objects)."""

from __future__ import annotations

from conftest import script

import plot_runs
from shellflip_mcap import read_run


def _lines(fig):
    return [len(ax.lines) for ax in fig.axes]


def test_per_controller_figures(swing_log):
    r = read_run(swing_log)
    for pushed in (False, True):
        fig = plot_runs.plot_controller(r, pushed)
        ep = plot_runs.pick(r, pushed)
        assert len(fig.axes) == len(plot_runs.PANELS) == 5
        assert _lines(fig) == [1] * 5
        for ax, (key, _) in zip(fig.axes, plot_runs.PANELS):
            x, y = ax.lines[0].get_data()
            assert list(x) == list(ep.t) and list(y) == list(plot_runs.series(ep, key))
            assert ax.get_ylabel()
        assert fig.axes[-1].get_xlabel() == "time t (s)"
        assert fig.axes[0].get_legend() is not None
        if pushed:
            assert len(fig.axes[0].patches) >= 1, "the push window is shaded"


def test_overlay_has_one_line_per_run(swing_log):
    runs = [read_run(swing_log), read_run(swing_log)]
    fig = plot_runs.plot_overlay(runs, pushed=False)
    assert _lines(fig) == [2] * 5
    assert len(fig.legends) == 1 and len(fig.legends[0].get_texts()) == 2


def test_script_writes_nonempty_pngs(swing_log, tmp_path):
    out = tmp_path / "figs"
    printed = script("plot_runs.py", swing_log, "--out", out, "--episode", "1", "--dpi", "40").stdout.split()
    names = sorted(p.name for p in out.iterdir())
    assert names == ["overlay_nopush.png", "overlay_push.png", "swing_nopush.png", "swing_push.png"]
    assert len(printed) == 4
    for p in out.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5_000
