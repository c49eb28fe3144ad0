"""Every script: --help works; bad input is one line `error: …` on stderr, exit 2, no traceback."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import script
from synthlog import SynthEpisode, write_log

SCRIPTS = ["table2.py", "plot_runs.py", "ope.py"]


def _extra(name, tmp_path, policy=None):
    """The arguments each script needs besides the logs."""
    if name == "plot_runs.py":
        return ["--out", tmp_path / "figs"]
    if name == "ope.py":
        return ["--policy", policy or tmp_path / "missing.npz"]
    return []


def _assert_one_line_error(proc, *words):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], lines[0]


@pytest.mark.parametrize("name", SCRIPTS)
def test_help(name):
    proc = script(name, "--help")
    assert "usage:" in proc.stdout and "RUN.mcap" in proc.stdout


@pytest.fixture
def good_policy(tmp_path):
    """A valid actor file in `shellflip export`'s format (untrained, random)."""
    rng = np.random.default_rng(0)
    names = "x,x_dot,theta,theta_dot,sin_phi,cos_phi,phi_dot,contact_force"
    arrays = {"bn.weight": np.ones(8, np.float32), "bn.bias": np.zeros(8, np.float32),
              "bn.running_mean": np.zeros(8, np.float32), "bn.running_var": np.ones(8, np.float32),
              "bn.eps": np.array([1e-5], np.float32), "l0.weight": rng.normal(size=(4, 8)).astype(np.float32),
              "l0.bias": np.zeros(4, np.float32), "l1.weight": rng.normal(size=(1, 4)).astype(np.float32),
              "l1.bias": np.zeros(1, np.float32), "features": np.frombuffer(names.encode(), np.uint8)}
    path = tmp_path / "actor.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("name", SCRIPTS)
def test_not_mcap(name, tmp_path, good_policy):
    bad = tmp_path / "notes.mcap"
    bad.write_text("hello, not an MCAP file\n" * 10)
    _assert_one_line_error(script(name, bad, *_extra(name, tmp_path, good_policy), check=False), "not an MCAP file")


@pytest.mark.parametrize("name", SCRIPTS)
def test_missing_file(name, tmp_path, good_policy):
    proc = script(name, tmp_path / "nope.mcap", *_extra(name, tmp_path, good_policy), check=False)
    _assert_one_line_error(proc, "no such file")


@pytest.mark.parametrize("name", SCRIPTS)
def test_no_shellflip_metadata(name, tmp_path, good_policy):
    ep = SynthEpisode(seed=0, obs=np.zeros((10, 7)), action=np.zeros(10), reward=np.zeros(10), end="truncated")
    log = write_log(tmp_path / "plain.mcap", "pid", [ep], metadata=False)
    proc = script(name, log, *_extra(name, tmp_path, good_policy), check=False)
    _assert_one_line_error(proc, "no 'shellflip' metadata")


def test_missing_and_bad_npz(tmp_path, swing_log):
    _assert_one_line_error(script("ope.py", swing_log, "--policy", tmp_path / "gone.npz", check=False),
                           "no such policy file")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"PK not really a zip")
    _assert_one_line_error(script("ope.py", swing_log, "--policy", junk, check=False), "not an npz file")
    empty = tmp_path / "empty.npz"
    np.savez(empty, something=np.zeros(3))
    _assert_one_line_error(script("ope.py", swing_log, "--policy", empty, check=False), "lacks array")


def test_ope_end_to_end_with_an_exported_format_policy(tmp_path):
    """ope.py on logs of the linear test system with the policy a = 0 (in `export`'s npz format)."""
    from synthlog import linear_episodes

    rng = np.random.default_rng(0)
    names = "x,x_dot,theta,theta_dot,sin_phi,cos_phi,phi_dot,contact_force"
    zero = {"bn.weight": np.ones(8, np.float32), "bn.bias": np.zeros(8, np.float32),
            "bn.running_mean": np.zeros(8, np.float32), "bn.running_var": np.ones(8, np.float32),
            "bn.eps": np.array([1e-5], np.float32), "l0.weight": rng.normal(size=(4, 8)).astype(np.float32),
            "l0.bias": np.zeros(4, np.float32), "l1.weight": np.zeros((1, 4), np.float32),
            "l1.bias": np.zeros(1, np.float32), "features": np.frombuffer(names.encode(), np.uint8)}
    policy = tmp_path / "zero.npz"
    np.savez(policy, **zero)
    logged = linear_episodes(20, 100, lambda o: -0.3 * o[:, 0], 0.9, noise=0.3)
    log = write_log(tmp_path / "lin.mcap", "lin", logged)
    out = script("ope.py", log, "--policy", policy, "--gamma", "0.9", "--bootstrap", "20").stdout
    assert "estimated value" in out and "no DDPG rollouts" in out
    # a = 0: x' = 0.95x, r = −x², so V(x) = −x²/(1 − 0.9·0.95²).
    exact = np.mean([-e.obs[0, 0] ** 2 / (1 - 0.9 * 0.95 ** 2) for e in logged])
    value = float(out.split("estimated value")[1].split()[0])
    assert abs(value - exact) < 0.02 * abs(exact)
