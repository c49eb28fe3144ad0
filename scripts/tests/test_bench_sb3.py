"""bench_sb3.py with the real binary and the real Stable-Baselines3: a short pair, bad input."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import ROOT, SCRIPTS

MJCF = ROOT / "mjcf" / "robot.xml"


def test_both_learners_are_measured_and_the_ratio_is_theirs(shellflip):
    out = subprocess.run([sys.executable, str(SCRIPTS / "bench_sb3.py"), str(MJCF), "--steps", "400",
                          "--reps", "1", "--binary", str(shellflip)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert lines[0].startswith("rep 1: Stable-Baselines3 DDPG ")
    assert lines[1].startswith("rep 1: shellflip DDPG ")
    row = json.loads(lines[-1])
    (ours,), (theirs,) = row["shellflip_env_steps_per_s"], row["sb3_env_steps_per_s"]
    assert ours > 0 and theirs > 0
    assert row["ratios"] == [ours / theirs] and row["ratio_of_best"] == ours / theirs


def test_bad_input_is_one_line(tmp_path):
    for args in (["--steps", "0"], ["--binary", str(tmp_path / "none")]):
        out = subprocess.run([sys.executable, str(SCRIPTS / "bench_sb3.py"), str(MJCF), *args],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2, out.stderr
        assert out.stderr.count("\n") == 1 and out.stderr.startswith("error: "), out.stderr
    out = subprocess.run([sys.executable, str(SCRIPTS / "bench_sb3.py"), str(tmp_path / "no.xml")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and out.stderr.startswith("error: cannot load"), out.stderr
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><geom/></mujoco>")
    out = subprocess.run([sys.executable, str(SCRIPTS / "bench_sb3.py"), str(bad)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("error: "), out.stderr
