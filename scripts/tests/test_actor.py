"""ope.py's numpy actor against the Rust actor: a tiny trained policy, exported,
evaluated with logging; the numpy forward pass must give the logged actions."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from conftest import ROOT, run, script

import ope
from shellflip import ACTOR_FEATURES
from shellflip_mcap import read_run


@pytest.fixture(scope="session")
def ddpg_files(shellflip, tmp_path_factory):
    """(actor.npz, eval log) of a DDPG policy trained for a few hundred steps."""
    help_text = subprocess.run([str(shellflip), "export", "--help"], capture_output=True, text=True).stdout
    if "--npz" not in help_text:
        pytest.skip("`shellflip export` is not built yet")
    tmp = tmp_path_factory.mktemp("ddpg")
    mjcf = ROOT / "mjcf" / "robot.xml"
    # One episode (the shortest run), 100 updates after a 900-step warm-up, with a
    # large actor learning rate so the actions move well away from the initial ≈ 0
    # without all saturating at ±1. Most of the time goes to the final evaluation.
    run([shellflip, "train", mjcf, "--out", tmp / "run", "--seed", 1, "--steps", 1, "--warmup-steps", 900,
         "--batch-size", 16, "--actor-lr", 0.001, "--threads", 1, "--eval-every", 100000, "--eval-episodes", 1])
    run([shellflip, "export", tmp / "run", "--npz", tmp / "actor.npz"])
    run([shellflip, "eval", mjcf, "--controller", "ddpg", "--policy", tmp / "run", "--episodes", 2,
         "--log", tmp / "ddpg.mcap"])
    return tmp / "actor.npz", tmp / "ddpg.mcap"


def test_numpy_actor_matches_rust(ddpg_files):
    npz, log = ddpg_files
    actor = ope.load_actor(npz)
    r = read_run(log)
    assert r.controller == "ddpg" and r.episodes
    obs = np.vstack([e.observations() for e in r.episodes])
    logged = np.concatenate([e.states["action"] for e in r.episodes])
    ours = actor(obs)
    assert np.max(np.abs(ours - logged)) < 1e-5
    # A weak check if the actions barely varied or all sat at the tanh's saturation.
    assert np.ptp(logged) > 0.05 and np.mean(np.abs(logged) < 0.99) > 0.25
    assert ope.action_mismatch([r], actor) < 1e-5


def test_ope_reports_monte_carlo_on_ddpg_rollouts(ddpg_files):
    npz, log = ddpg_files
    res = json.loads(script("ope.py", log, "--policy", npz, "--bootstrap", "20", "--json").stdout)
    assert res["mc_episodes"] == 2 and res["mc_value"] is not None
    assert res["fqe_ci"][0] <= res["fqe_value"] <= res["fqe_ci"][1]
    assert res["max_action_diff"] < 1e-5


def test_the_exported_features_are_the_rust_sides_and_ope_computes_each(ddpg_files):
    npz, _ = ddpg_files
    with np.load(npz) as arrays:
        names = bytes(arrays["features"].astype(np.uint8)).decode().split(",")
    assert tuple(names) == ACTOR_FEATURES
    assert set(names) <= set(ope.FEATURES)
    obs = np.arange(14.0).reshape(2, 7)
    assert np.array_equal(ope.FEATURES["phi_dot"](obs), obs[:, 5])
    assert np.array_equal(ope.FEATURES["cos_phi"](obs), np.cos(obs[:, 4]))
