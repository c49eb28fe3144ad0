"""`shellflip export --onnx` in ONNX Runtime, against the Rust actor: the same
actions on the observations of real episodes, and the same recoveries when
ONNX Runtime alone drives the Gymnasium env (scripts/examples/onnx_control_loop.py)."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import onnxruntime as ort
import pytest
from conftest import ROOT, run, script

from shellflip import OBS_FIELDS
from shellflip_mcap import read_run

MJCF = ROOT / "mjcf" / "robot.xml"


@pytest.fixture(scope="session")
def onnx_run(shellflip, tmp_path_factory):
    """A policy that recovers (the default training cut to 40 000 env steps: seed 0
    validates at 100 % from 30 000), its ONNX file, `eval --json` of 20 episodes
    with their log, and an eval log of 80 more (plain and pushed)."""
    tmp = tmp_path_factory.mktemp("onnx")
    run([shellflip, "train", MJCF, "--out", tmp / "run", "--seed", 0, "--steps", 40000, "--eval-every", 10000,
         "--final-episodes", 10, "--threads", 1])
    run([shellflip, "export", tmp / "run", "--onnx", tmp / "policy.onnx"])
    row = json.loads(run([shellflip, "eval", MJCF, "--controller", "ddpg", "--policy", tmp / "run",
                          "--episodes", 20, "--threads", 1, "--json", "--log", tmp / "eval20.mcap"]).stdout)
    run([shellflip, "eval", MJCF, "--controller", "ddpg", "--policy", tmp / "run", "--episodes", 40,
         "--push", 10, "--seed", 7, "--log", tmp / "eval80.mcap"])
    return tmp, row


def session(path) -> ort.InferenceSession:
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def test_onnx_runtime_computes_the_rust_actor_on_10000_real_observations(onnx_run):
    tmp, _ = onnx_run
    r = read_run(tmp / "eval80.mcap")
    obs = np.vstack([e.observations() for e in r.episodes])
    logged = np.concatenate([e.states["action"] for e in r.episodes])
    assert len(obs) >= 10_000
    ours = session(tmp / "policy.onnx").run(["action"], {"observation": obs.astype(np.float32)})[0]
    assert ours.shape == (len(obs), 1)
    assert np.max(np.abs(ours[:, 0] - logged)) <= 1e-5
    # A weak check if the policy's actions barely varied.
    assert np.ptp(logged) > 1.0


def test_the_model_says_what_goes_in_and_what_comes_out(onnx_run):
    tmp, _ = onnx_run
    s = session(tmp / "policy.onnx")
    (inp,), (out,) = s.get_inputs(), s.get_outputs()
    assert (inp.name, inp.shape, out.name, out.shape) == ("observation", ["batch", 7], "action", ["batch", 1])
    meta = s.get_modelmeta().custom_metadata_map
    assert json.loads(meta["observation_fields"]) == list(OBS_FIELDS)
    assert json.loads(meta["observation_units"]) == ["m", "m/s", "rad", "rad/s", "rad", "rad/s", "N"]
    assert float(meta["control_hz"]) == 50.0 and meta["task"] == "nominal"
    assert "[-1, 1]" in meta["action"] and "hip" in meta["action"]


def test_onnx_runtime_alone_drives_the_env_as_eval_does(onnx_run):
    """Closed loop, ONNX Runtime alone computing every action. The episodes start on
    eval's trajectories, but the contacts amplify ONNX Runtime's float rounding (1e-7 in
    the action) within a few steps, so they are compared as eval compares controllers:
    as many starts recovered, in the same median time (within one control step)."""
    tmp, row = onnx_run
    logged = read_run(tmp / "eval20.mcap").episodes
    loop = json.loads(script("examples/onnx_control_loop.py", tmp / "policy.onnx", MJCF, "--episodes", 20).stdout)
    assert [e["seed"] for e in loop["episodes"]] == [e.seed for e in logged]
    times = [e["recovered_since"] for e in loop["episodes"] if e["recovered"]]
    assert len(times) == round(row["success_rate"] * 20) >= 18
    eval_times = [e.recovered_since for e in logged if e.end == "recovered"]
    assert abs(np.median(times) - np.median(eval_times)) <= 0.02 + 1e-9
    assert loop["actions"] > 0 and loop["latency_us"]["median"] > 0


@pytest.mark.parametrize("case", ["no run", "over the checkpoint", "a directory"])
def test_export_onnx_refusals_are_one_line(shellflip, onnx_run, tmp_path, case):
    tmp, _ = onnx_run
    run_dir, target = {
        "no run": (tmp_path / "nothing", tmp_path / "p.onnx"),
        "over the checkpoint": (tmp / "run", tmp / "run" / "checkpoint.bin"),
        "a directory": (tmp / "run", tmp_path),
    }[case]
    before = (tmp / "run" / "checkpoint.bin").read_bytes()
    proc = subprocess.run([str(shellflip), "export", str(run_dir), "--onnx", str(target)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert (tmp / "run" / "checkpoint.bin").read_bytes() == before
