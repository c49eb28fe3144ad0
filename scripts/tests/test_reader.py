"""shellflip_mcap.py: episodes rebuilt from a log, and logs cut off mid-way."""

from __future__ import annotations

import numpy as np
import pytest
from synthlog import SynthEpisode, write_log

from shellflip_mcap import EFFORT_FIELDS, STATE_FIELDS, LogError, read_run


def test_real_log_rebuilds_its_episodes(swing_log):
    r = read_run(swing_log)
    assert r.controller == "swing" and not r.truncated and r.incomplete_episodes == 0
    assert len(r.plain) == 4 and len(r.pushed) == 4
    assert [e.seed for e in r.plain] == [e.seed for e in r.pushed]
    assert r.robot_xml and b"<mujoco" in r.robot_xml
    assert 0.5 < r.edge_angle < 3.0
    for e in r.episodes:
        assert set(e.states) == set(STATE_FIELDS) | set(EFFORT_FIELDS)
        assert np.all(np.isfinite(e.states["actuator_energy"])) and np.all(e.states["peak_hip_torque"] >= 0)
        assert np.all(np.diff(e.t) > 0) and e.t[0] == 0.0
        assert e.events[0]["kind"] == "episode_start" and e.end in ("recovered", "truncated", "unstable")
        assert e.observations().shape == (len(e.t), 7)
    assert all(e.push == {"force_n": 10.0, "start_s": 1.0, "duration_s": 0.2} for e in r.pushed)


def _episodes(n):
    return [SynthEpisode(seed=i, obs=np.full((200, 7), float(i)), action=np.zeros(200), reward=-np.ones(200),
                         end="truncated") for i in range(n)]


def test_cut_off_file_yields_its_complete_episodes(tmp_path):
    full = write_log(tmp_path / "full.mcap", "pid", _episodes(6))
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    r = read_run(cut)
    assert r.truncated
    assert 1 <= len(r.episodes) < 6
    assert [e.index for e in r.episodes] == list(range(len(r.episodes)))
    assert all(len(e.t) == 200 for e in r.episodes)


def test_file_cut_before_any_episode_ends_is_a_clear_error(tmp_path):
    full = write_log(tmp_path / "full.mcap", "pid", _episodes(1))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[:600])
    with pytest.raises(LogError, match="cut off before the first episode ended"):
        read_run(cut)


def test_real_log_cut_off(swing_log, tmp_path):
    data = swing_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    try:
        r = read_run(cut)
    except LogError as e:
        assert "no complete episode" in str(e)
    else:
        assert r.truncated and 0 < len(r.episodes) < 8
