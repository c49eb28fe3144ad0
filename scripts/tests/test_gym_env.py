"""The Gymnasium environment ``shellflip/Recovery-v0``: the Rust env's task, exactly, from Python."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import ROOT, run
from gymnasium.utils.env_checker import check_env

import shellflip as sf
from shellflip_mcap import OBS_FIELDS, read_run

MJCF = str(ROOT / "mjcf" / "robot.xml")


def make(**kw):
    return gym.make("shellflip/Recovery-v0", mjcf=MJCF, **kw)


def test_check_env_passes():
    """Gymnasium's checker passes; its only remarks are on the observation's
    infinite bounds, which are true (velocities and forces have no bound)."""
    env = make().unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    remarks = sorted(str(w.message) for w in caught)
    assert len(remarks) == 2, remarks
    assert "maximum value is infinity" in remarks[0] and "minimum value is -infinity" in remarks[1]


def test_spaces_and_info_are_the_rust_envs():
    env = make()
    assert env.observation_space.shape == (sf.OBS_DIM,) == (7,)
    assert env.observation_space.dtype == np.float64
    assert env.action_space.shape == (1,) and env.action_space.low[0] == -1 and env.action_space.high[0] == 1
    obs, info = env.reset(seed=3)
    assert [info[k] for k in OBS_FIELDS] == obs.tolist() and info["t"] == 0.0
    obs, reward, terminated, truncated, info = env.step(np.array([0.5]))
    assert {"t", "recovered", "recovered_since", "unstable", "pushing", "feet_down", *OBS_FIELDS} == set(info)
    assert [info[k] for k in OBS_FIELDS] == obs.tolist()
    assert info["t"] == pytest.approx(env.unwrapped.dt) and not (terminated or truncated)
    assert env.unwrapped.config["push"] is None


def test_replay_of_a_rust_eval_log_is_bitwise_identical(swing_log):
    """Every observation, reward and ending of `shellflip eval --log` (plain and
    pushed episodes), replayed from the same seeds and actions."""
    run_ = read_run(swing_log)
    assert len(run_.episodes) == 8 and len(run_.pushed) == 4
    env = make()
    for ep in run_.episodes:
        obs, _ = env.reset(seed=ep.seed, options={"push": ep.push})
        n = len(ep.t)
        for i in range(n):
            logged = np.array([ep.states[k][i] for k in OBS_FIELDS])
            assert obs.tobytes() == logged.tobytes(), (ep.index, i)
            obs, reward, terminated, truncated, info = env.step(np.array([ep.states["action"][i]]))
            assert reward == ep.states["reward"][i], (ep.index, i)
            assert (terminated or truncated) == (i == n - 1), (ep.index, i)
        assert {"recovered": terminated, "truncated": truncated and not info["unstable"],
                "unstable": info["unstable"]}[ep.end]
        if terminated:
            assert info["recovered_since"] == ep.recovered_since


def test_python_log_of_the_replay_gives_compare_the_same_table(swing_log, shellflip, tmp_path):
    run_ = read_run(swing_log)
    out = tmp_path / "replay.mcap"
    env = make()
    with sf.McapLog(out, MJCF, "swing", seed=0) as log:
        for ep in run_.episodes:
            env.reset(seed=ep.seed, options={"push": ep.push})
            for a in ep.states["action"]:
                env.step(np.array([a]))
            log.add(env)
    assert not (tmp_path / "replay.mcap.partial").exists()
    rows = [json.loads(run([shellflip, "compare", p, "--json"]).stdout)["runs"][0] for p in (swing_log, out)]
    assert rows[0] == rows[1] and rows[0]["episodes"] == 4


def test_sync_vector_env_matches_single_envs():
    venv = gym.vector.SyncVectorEnv([lambda: make(), lambda: make(task="push")])
    obs, _ = venv.reset(seed=[11, 12])
    singles = [make(), make(task="push")]
    ref = [e.reset(seed=s)[0] for e, s in zip(singles, (11, 12))]
    assert np.array_equal(obs, np.stack(ref))
    pushed = np.zeros(2, dtype=int)
    for k in range(80):
        a = np.array([[np.sin(k / 5)], [np.cos(k / 7)]])
        obs, rew, term, trunc, info = venv.step(a)
        pushed += info["pushing"]
        for j, e in enumerate(singles):
            o, r, *_ = e.step(a[j])
            assert np.array_equal(obs[j], o) and rew[j] == r
    # The pushed env felt its push (10 N for 0.2 s = 10 steps), the other did not.
    assert pushed.tolist() == [0, 10]
    assert singles[1].unwrapped.config["push"] == {"force_n": 10.0, "start_s": 1.0, "duration_s": 0.2}


def test_same_seed_same_trajectory_and_options():
    a, b = make(push=25.0), make(config={"push": {"force_n": 25.0, "start_s": 1.0, "duration_s": 0.2}})
    for env in (a, b):
        env.reset(seed=5)
    for k in range(70):
        act = np.array([np.sin(k / 4)])
        ra, rb = a.step(act), b.step(act)
        assert ra[0].tobytes() == rb[0].tobytes() and ra[1] == rb[1] and ra[4] == rb[4]
    # A reset option replaces the push for later episodes; a start option sets the state.
    obs, _ = a.reset(seed=5, options={"push": None, "start": {"roll": 0.3, "roll_rate": 0.0, "legs": [0.1] * 4}})
    assert a.unwrapped.config["push"] is None
    assert obs[4] == pytest.approx(0.3, abs=1e-6) and obs[2] == pytest.approx(0.1, abs=1e-9)


def test_config_changes_the_episode():
    env = make(config={"time_limit_s": 0.1, "reward": {"recovery_bonus": 50.0}})
    env.reset(seed=0)
    steps = 0
    while True:
        *_, terminated, truncated, info = env.step(np.array([0.0]))
        steps += 1
        if terminated or truncated:
            break
    assert steps == 5 and truncated and not info["unstable"]
    assert env.unwrapped.config["reward"]["recovery_bonus"] == 50.0


def _cli_error(*args) -> str:
    proc = subprocess.run([str(ROOT / "target" / "release" / "shellflip"), *map(str, args)],
                          capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert line.startswith("error: ") and "\n" not in line
    return line.removeprefix("error: ")


def test_errors_are_exceptions_with_the_binarys_messages(tmp_path, shellflip):
    missing = tmp_path / "missing.xml"
    with pytest.raises(sf.ShellflipError) as e:
        gym.make("shellflip/Recovery-v0", mjcf=str(missing))
    assert str(e.value) == _cli_error("inspect", missing)

    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body name='a'><geom type='nope'/></body></worldbody></mujoco>\n")
    with pytest.raises(sf.ShellflipError) as e:
        gym.make("shellflip/Recovery-v0", mjcf=str(broken))
    assert str(e.value) == _cli_error("inspect", broken) and "\n" not in str(e.value)

    noshell = tmp_path / "noshell.xml"
    noshell.write_text("<mujoco><worldbody><geom name='floor' type='plane' size='1 1 1'/></worldbody></mujoco>\n")
    with pytest.raises(sf.ShellflipError) as e:
        gym.make("shellflip/Recovery-v0", mjcf=str(noshell))
    # The first problem and the count of the rest, as every command but `inspect` (which lists them all) says.
    assert str(e.value) == _cli_error("bench", noshell)

    env = make(config={"time_limit_s": 0.04})
    env.reset(seed=0)
    env.step(np.array([0.0]))
    with pytest.raises(sf.ShellflipError, match="^action must be finite, got NaN$"):
        env.step(np.array([np.nan]))
    with pytest.raises(sf.ShellflipError, match="^action must hold exactly one number, got 2$"):
        env.step(np.array([0.1, 0.2]))
    *_, truncated, _ = env.step([0.0])  # the bad actions left the state alone; a list is an action
    assert truncated
    with pytest.raises(sf.ShellflipError, match="^step called on an episode that is over; call reset$"):
        env.unwrapped.step(np.array([0.0]))

    with pytest.raises(sf.ShellflipError, match="^unknown env config key 'reward.bonus'$"):
        make(config={"reward": {"bonus": 1}})
    # One validation, the Rust environment's: the same rules as the binary's.
    with pytest.raises(sf.ShellflipError, match="^invalid environment setting: control_hz must be positive"):
        make(config={"control_hz": 0})
    with pytest.raises(sf.ShellflipError, match="push duration_s must be positive, got 0"):
        make(push={"force_n": 10, "duration_s": 0})
    with pytest.raises(sf.ShellflipError, match="reward weight leg_angle must be finite and at most"):
        make(config={"reward": {"leg_angle": 1e308}})
    with pytest.raises(sf.ShellflipError, match="^bad env config: invalid type"):
        make(config={"time_limit_s": "long"})
    with pytest.raises(sf.ShellflipError, match="^unknown task 'fly'"):
        make(task="fly")
    with pytest.raises(sf.ShellflipError, match="^invalid environment setting: a push at start_s = -1 s never acts"):
        make(push={"force_n": 10, "start_s": -1})
    with pytest.raises(sf.ShellflipError, match="^controller name must be"):
        sf.McapLog(tmp_path / "x.mcap", MJCF, "no spaces")
    log = sf.McapLog(tmp_path / "y.mcap", MJCF, "sac")
    fresh = make()
    fresh.reset(seed=0)
    with pytest.raises(sf.ShellflipError, match="^the environment's episode has not ended"):
        log.add(fresh)

    # The binary's output rule: a log never replaces its model, nor a directory.
    model = tmp_path / "robot.xml"
    original = (ROOT / "mjcf" / "robot.xml").read_bytes()
    model.write_bytes(original)
    with pytest.raises(sf.ShellflipError, match="an input of this command"):
        sf.McapLog(model, model, "sac")
    assert model.read_bytes() == original
    with pytest.raises(sf.ShellflipError, match="directory"):
        sf.McapLog(tmp_path, MJCF, "sac")
    assert not (tmp_path / "robot.xml.partial").exists() and not tmp_path.with_name(tmp_path.name + ".partial").exists()


def test_no_panic_crosses_the_boundary():
    """Rust errors arrive as ShellflipError, never as pyo3's PanicException."""
    env = make()
    env.reset(seed=0)
    for bad in (np.inf, -np.inf, np.nan):
        with pytest.raises(sf.ShellflipError):
            env.step(np.array([bad]))
    with pytest.raises(sf.ShellflipError):
        env.step("left")
    with pytest.raises(sf.ShellflipError):
        env.reset(seed=2**64)


def test_the_gil_is_released_while_stepping():
    """With a switch interval far longer than the test, another Python thread
    can only run while the stepping thread has released the GIL itself."""
    env = make(config={"time_limit_s": 1e6})
    env.reset(seed=0)
    state = {"phase": "before"}
    woke, seen = threading.Event(), []

    def other():
        woke.wait()
        seen.append(state["phase"])

    old = sys.getswitchinterval()
    t = threading.Thread(target=other)
    t.start()
    try:
        sys.setswitchinterval(1000.0)
        state["phase"] = "stepping"
        woke.set()
        # Ends as soon as the other thread has run (within a few steps when
        # the GIL is released); the bound only stops a failing test.
        for _ in range(200_000):
            if seen:
                break
            env.step(np.array([0.2]))
        state["phase"] = "done"
    finally:
        sys.setswitchinterval(old)
        t.join()
    assert seen == ["stepping"]


def test_short_sb3_sac_run_writes_a_log_compare_accepts(tmp_path, shellflip):
    log = tmp_path / "sac.mcap"
    proc = run([sys.executable, ROOT / "scripts" / "examples" / "sb3_sac.py", MJCF, "--steps", 3000,
                "--learning-starts", 2000, "--episodes", 2, "--push", 10, "--log", log])
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["steps"] == 3000 and summary["episodes"] == 2
    out = json.loads(run([shellflip, "compare", log, "--json"]).stdout)
    row = out["runs"][0]
    assert row["controller"] == "sac" and row["episodes"] == 2
    assert row["success_rate"] == summary["success_rate"]
    assert row["push_success_rate"] is not None
    assert read_run(log).parameters["algorithm"].startswith("SAC")


def test_sb3_example_bad_input_is_one_line(tmp_path):
    proc = subprocess.run([sys.executable, ROOT / "scripts" / "examples" / "sb3_sac.py", tmp_path / "nope.xml",
                           "--log", tmp_path / "x.mcap"], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.startswith("error: ") and len(proc.stderr.strip().splitlines()) == 1


def test_randomized_task_passes_the_checker_and_replays_a_rust_log(shellflip, tmp_path):
    """``task="randomized"`` is the Rust randomized task: Gymnasium's checker
    passes, and a `shellflip eval --task randomized` log replays bit for bit."""
    env = make(task="randomized").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert len(caught) == 2, sorted(str(w.message) for w in caught)
    assert env.config["randomization"]["friction"] == [0.3, 1.2]
    log = tmp_path / "bangbang.mcap"
    run([shellflip, "eval", MJCF, "--controller", "bangbang", "--task", "randomized",
         "--episodes", 3, "--log", log, "--json"])
    run_ = read_run(log)
    assert run_.task == "randomized" and len(run_.episodes) == 3
    env = make(task="randomized")
    for ep in run_.episodes:
        obs, _ = env.reset(seed=ep.seed)
        for i in range(len(ep.t)):
            logged = np.array([ep.states[k][i] for k in OBS_FIELDS])
            assert obs.tobytes() == logged.tobytes(), (ep.index, i)
            obs, reward, *_ = env.step(np.array([ep.states["action"][i]]))
            assert reward == ep.states["reward"][i], (ep.index, i)
    # The nominal task's first observation differs: the draw is the task's.
    nominal, _ = make().reset(seed=run_.episodes[0].seed)
    assert nominal.tobytes() != make(task="randomized").reset(seed=run_.episodes[0].seed)[0].tobytes()


def test_joints_mode_passes_the_checker_with_its_spaces():
    """``action="joints"``: eight servo targets in, the 41-number observation out
    (the paper's seven, then the robot's own sensing), and Gymnasium's checker passes."""
    env = make(action="joints").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert len(caught) == 2, sorted(str(w.message) for w in caught)
    assert env.action_space.shape == (8,) and env.action_space.low.tolist() == [-1.0] * 8
    assert env.observation_space.shape == (41,) == (7 + len(sf.PROPRIO_FIELDS),)
    assert env.config["action"] == "joints"
    obs, info = env.reset(seed=3)
    assert obs.shape == (41,) and [info[k] for k in OBS_FIELDS] == obs[:7].tolist()
    action = np.array([0.2, 0.2, 0.2, 0.2, 0.5, 0.5, 0.5, 0.5])
    obs, *_ = env.step(action)
    fields = list(sf.PROPRIO_FIELDS)
    last = obs[7 + fields.index("last_hip_fl"):7 + fields.index("last_knee_hr") + 1]
    assert last.tolist() == action.tolist()
    gravity = obs[7 + fields.index("gravity_x"):7 + fields.index("gravity_z") + 1]
    assert np.linalg.norm(gravity) == pytest.approx(1.0)
    with pytest.raises(sf.ShellflipError, match="exactly 8 numbers"):
        env.step(np.array([0.5]))
    with pytest.raises(sf.ShellflipError, match="unknown action mode"):
        make(action="torque")
