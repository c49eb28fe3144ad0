"""Shared fixtures: the repository, the release binary, and MCAP logs it writes once per session."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import shellflip_mcap  # noqa: F401  (imported first: it sets numpy's thread count)

# pyproject.toml puts scripts/ on the import path (pytest's `pythonpath`).
ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository's top directory."""
    return ROOT


@pytest.fixture(scope="session")
def shellflip() -> Path:
    """The release binary (CI builds it with ``cargo test --release`` first)."""
    exe = ROOT / "target" / "release" / "shellflip"
    if not exe.is_file():
        pytest.fail(f"{exe} not found: run `cargo build --release` first")
    return exe


def run(cmd: list, **kw) -> subprocess.CompletedProcess:
    """Runs a command, capturing text output; fails the test with its stderr if it fails."""
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        pytest.fail(f"{' '.join(map(str, cmd))} exited {proc.returncode}: {proc.stderr.strip()}")
    return proc


def script(name: str, *args, check: bool = True) -> subprocess.CompletedProcess:
    """Runs ``scripts/{name}`` with this Python."""
    cmd = [sys.executable, SCRIPTS / name, *args]
    if check:
        return run(cmd)
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True)


@pytest.fixture(scope="session")
def swing_log(shellflip, tmp_path_factory) -> Path:
    """An eval batch of the scripted swing, 4 episodes plus the same 4 pushed with 10 N."""
    path = tmp_path_factory.mktemp("logs") / "swing.mcap"
    run([shellflip, "eval", ROOT / "mjcf" / "robot.xml", "--controller", "swing", "--episodes", 4,
         "--push", 10, "--log", path, "--json"])
    return path


@pytest.fixture(scope="session")
def worst_log(shellflip, tmp_path_factory) -> tuple[Path, dict]:
    """A tiny real worst-case search of bangbang (2 episodes; pushes at 0 s only, 500 N
    steps), logged: the log and the row ``eval --json`` printed."""
    path = tmp_path_factory.mktemp("logs") / "bangbang.mcap"
    out = run([shellflip, "eval", ROOT / "mjcf" / "robot.xml", "--controller", "bangbang", "--episodes", 2,
               "--tolerance", "worst", "--tolerance-step", 100, "--tolerance-resolution", 500,
               "--log", path, "--json"])
    return path, json.loads(out.stdout)


@pytest.fixture(scope="session")
def train_run(shellflip, tmp_path_factory) -> Path:
    """A short DDPG run (400 env steps, untrained): its directory, whose train.mcap
    holds the training curve and two validation rollouts (the first with 3D)."""
    run_dir = tmp_path_factory.mktemp("train") / "run"
    run([shellflip, "train", ROOT / "mjcf" / "robot.xml", "--out", run_dir, "--seed", 3, "--steps", 400,
         "--warmup-steps", 1000, "--eval-every", 200, "--eval-episodes", 1, "--threads", 1])
    return run_dir
