"""Property tests (hypothesis) of the Python env's constructor, ``reset(options=…)`` and
``step``: any input gives a valid observation (and finite rewards) or a
``ShellflipError`` with a one-line message — never a crash, another exception, or a
non-finite number — and the Python log keeps the binary's output rule on every way out."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import shellflip as sf

MJCF = str(ROOT / "mjcf" / "robot.xml")

#: Numbers a hostile caller passes: every float (NaN, ±inf, 1e308 …) and huge integers.
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-300, 2**64 - 1, 10**12]),
)
#: Anything JSON-ish in place of a number or an object.
ANYTHING = st.one_of(
    NUMBERS, st.none(), st.booleans(), st.text(max_size=5),
    st.lists(NUMBERS, max_size=3), st.dictionaries(st.text(max_size=4), NUMBERS, max_size=2),
)

#: The env config's keys, each with a value of any kind (its own or another's).
CONFIG = st.fixed_dictionaries({}, optional={
    "control_hz": ANYTHING,
    "time_limit_s": ANYTHING,
    "reset_noise": st.fixed_dictionaries({}, optional={k: ANYTHING for k in ("roll", "roll_rate", "leg")}),
    "reward": st.fixed_dictionaries({}, optional={
        k: ANYTHING for k in ("leg_angle", "angular_velocity", "foot_position", "recovery_bonus",
                              "energy_shaping", "shaping_discount", "action_rate")}),
    "recovery": st.fixed_dictionaries({}, optional={
        k: ANYTHING for k in ("max_tilt", "min_feet", "min_height_frac", "max_angular_speed", "hold_s")}),
    "push": ANYTHING,
})
PUSH = st.one_of(
    st.none(), NUMBERS, st.booleans(), st.text(max_size=3),
    st.fixed_dictionaries({}, optional={k: ANYTHING for k in ("force_n", "start_s", "duration_s", "x")}),
)
START = st.one_of(
    ANYTHING,
    st.fixed_dictionaries({}, optional={
        "roll": ANYTHING, "roll_rate": ANYTHING,
        "legs": st.one_of(ANYTHING, st.lists(NUMBERS, min_size=0, max_size=5))}),
)
ACTION = st.one_of(
    ANYTHING, st.lists(st.lists(NUMBERS, max_size=2), max_size=2),
    st.builds(lambda v: np.array(v, dtype=np.float64), st.lists(NUMBERS.filter(lambda x: abs(x) < 1e300), max_size=3)),
)
SETTINGS = settings(max_examples=500, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def one_line(e: sf.ShellflipError) -> None:
    """The binary's kind of message: one non-empty line."""
    text = str(e)
    assert text and "\n" not in text and "panicked" not in text, text


def valid(obs) -> None:
    assert isinstance(obs, np.ndarray) and obs.shape == (sf.OBS_DIM,) and obs.dtype == np.float64
    assert np.all(np.isfinite(obs)), obs


def finite_steps(env, n: int = 5) -> None:
    """A few steps: finite observations and rewards (check_env would pass them)."""
    for k in range(n):
        obs, reward, terminated, truncated, _ = env.step(np.array([0.5 if k % 2 else -0.5]))
        valid(obs)
        assert math.isfinite(reward), reward
        if terminated or truncated:
            break


@SETTINGS
@given(config=CONFIG, push=PUSH, task=st.sampled_from(sf.TASKS))
def test_any_construction_is_an_env_or_one_shellflip_error(config, push, task):
    try:
        env = sf.RecoveryEnv(MJCF, task=task, push=push, config=config)
    except sf.ShellflipError as e:
        one_line(e)
        return
    obs, _ = env.reset(seed=0)
    valid(obs)
    finite_steps(env)


_ENV = {}


def shared_env():
    """One env for the reset and step properties (a model load per example is slow)."""
    if "env" not in _ENV:
        _ENV["env"] = sf.RecoveryEnv(MJCF)
    return _ENV["env"]


@SETTINGS
@given(push=PUSH, start=START, seed=st.one_of(st.none(), st.integers(-(2**70), 2**70)))
def test_any_reset_is_a_valid_start_or_one_shellflip_error(push, start, seed):
    env = shared_env()
    options = {}
    if push is not None or start is None:
        options["push"] = push
    if start is not None:
        options["start"] = start
    try:
        obs, info = env.reset(seed=seed, options=options)
    except sf.ShellflipError as e:
        one_line(e)
        env.reset(seed=0, options={"push": None})  # the env stays usable
        return
    valid(obs)
    assert info["t"] == 0.0
    finite_steps(env)


@SETTINGS
@given(action=ACTION)
def test_any_action_is_a_step_or_one_shellflip_error(action):
    env = shared_env()
    env.reset(seed=1, options={"push": None})
    try:
        obs, reward, *_ = env.step(action)
    except sf.ShellflipError as e:
        one_line(e)
        return
    valid(obs)
    assert math.isfinite(reward)


def test_a_python_log_leaves_nothing_on_an_exception_and_never_follows_a_planted_partial(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError):
        with sf.McapLog("w.mcap", MJCF, "py"):
            raise ValueError("boom")

    def failing(obs):
        raise RuntimeError("the policy fails")

    with pytest.raises(RuntimeError):
        sf.evaluate(failing, MJCF, episodes=1, log="e.mcap")
    log = sf.McapLog("d.mcap", MJCF, "py")
    del log
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    victim = tmp_path / "victim"
    victim.write_text("kept")
    (tmp_path / "p.mcap.partial").symlink_to(victim)
    sf.McapLog("p.mcap", MJCF, "py").abandon()
    assert victim.read_text() == "kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["victim"]
    # The .partial name is an output too: never an input, a directory or a device.
    (tmp_path / "q.mcap.partial").mkdir()
    with pytest.raises(sf.ShellflipError, match="is a directory"):
        sf.McapLog("q.mcap", MJCF, "py")


def test_a_second_thread_on_one_env_gets_a_shellflip_error():
    env = sf.RecoveryEnv(MJCF, config={"time_limit_s": 1e9})
    env.reset(seed=0)
    errors, stop = [], threading.Event()

    def stepper():
        while not stop.is_set():
            try:
                env.step([0.2])
            except Exception as e:
                errors.append((type(e).__name__, str(e)))

    threads = [threading.Thread(target=stepper) for _ in range(2)]
    for t in threads:
        t.start()
    threading.Event().wait(1.0)
    stop.set()
    for t in threads:
        t.join()
    assert {kind for kind, _ in errors} == {"ShellflipError"}, set(errors)
    assert any("in use by another thread" in text for _, text in errors), set(errors)


def test_reset_refuses_what_the_constructor_refuses():
    env = shared_env()
    for options, words in [
        ({"push": 1e30}, "force_n"),
        ({"push": {"force_n": 1, "start_s": 100}}, "never acts"),
        ({"push": {"force_n": 1, "duration_s": 0}}, "duration_s"),
        ({"start": {"legs": [100, 0, 0, 0]}}, "hips' range"),
        ({"start": {"roll_rate": 1e300}}, "roll_rate"),
    ]:
        with pytest.raises(sf.ShellflipError, match=words):
            env.reset(seed=0, options=options)
    with pytest.raises(sf.ShellflipError, match="must be an object of named keys"):
        sf.RecoveryEnv(MJCF, config={"randomization": [[3.5, 3.5]]})
    # A list of one number is an action.
    env.reset(seed=0, options={"push": None})
    assert math.isfinite(env.step([0.2])[1])


def test_compare_refuses_forged_times_and_escapes_a_controller_name(tmp_path, shellflip):
    """A forged log (negative or NaN times, a hold starting before the episode) is refused in
    one line; a controller name holding a terminal escape is printed escaped, never raw."""
    import subprocess

    from synthlog import SynthEpisode, write_log

    def episode(**kw):
        n = 50
        base = dict(seed=0, obs=np.zeros((n, sf.OBS_DIM)), action=np.zeros(n), reward=np.zeros(n),
                    end="recovered", since=0.4)
        return SynthEpisode(**{**base, **kw})

    def compare(path):
        return subprocess.run([str(shellflip), "compare", str(path)], capture_output=True, text=True)

    for name, ep in [("since", episode(since=-5.0)), ("nan", episode(since=float("nan"))),
                     ("late", episode(since=1e9))]:
        proc = compare(write_log(tmp_path / f"{name}.mcap", "pid", [ep]))
        assert proc.returncode == 2, proc.stdout
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    proc = compare(write_log(tmp_path / "esc.mcap", "a\x1b[2Jb", [episode()]))
    assert proc.returncode == 0, proc.stderr
    assert "\x1b" not in proc.stdout and "a\\u{1b}[2Jb" in proc.stdout, proc.stdout
