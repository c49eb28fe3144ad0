"""scripts/make_robot.py: the second robot is exactly its output, and a refused write is one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import make_robot

ROOT = Path(__file__).resolve().parents[2]


def test_small_xml_is_the_scripts_output(tmp_path: Path) -> None:
    out = tmp_path / "small.xml"
    assert make_robot.main(["--preset", "small", "--out", str(out)]) == 0
    assert out.read_text() == (ROOT / "mjcf" / "small.xml").read_text()
    assert list(tmp_path.iterdir()) == [out]


def test_the_thin_shell_matches_robot_xml_within_half_a_percent() -> None:
    # robot.xml's shell: R 0.55, h 0.10, 1 m long, 3.8 kg; its <inertial> is at z 0.2733 with
    # I = (0.5130, 0.5626, 0.8643) kg m².
    p = make_robot.Params(
        **{**make_robot.SMALL.__dict__, "length": 1.0, "arc_radius": 0.55, "chord_height": 0.10, "shell_mass": 3.8}
    )
    z, inertia = make_robot.thin_shell_inertia(p)
    assert abs(z / 0.2733 - 1) < 5e-3, z
    for got, want in zip(inertia, (0.5130, 0.5626, 0.8643)):
        assert abs(got / want - 1) < 5e-3, inertia


def test_an_unwritable_output_is_one_line_and_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "missing-dir" / "robot.xml"
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "make_robot.py"), "--preset", "small", "--out", str(target)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: cannot write"), r.stderr
    assert not target.parent.exists()
