"""The definitions both sides use (observation fields, the paper's Table 2, the
roll hysteresis, the standard push) come from the Rust code through the
``shellflip`` module, and agree with what the binary writes and prints."""

from __future__ import annotations

import json

import numpy as np
from conftest import ROOT, run
from mcap.reader import make_reader
from synthlog import SynthEpisode, write_log

import table2
from shellflip import OBS_DIM, PAPER_TABLE2, ROLL_HYSTERESIS, STANDARD_PUSH, RecoveryEnv
from shellflip import OBS_FIELDS as RUST_OBS_FIELDS
from shellflip_mcap import OBS_FIELDS, STATE_FIELDS, read_run


def test_observation_fields_are_the_logged_states(swing_log):
    with open(swing_log, "rb") as f:
        summary = make_reader(f).get_summary()
    (schema,) = [s for s in summary.schemas.values() if s.name == "shellflip.State"]
    props = set(json.loads(schema.data)["properties"])
    # Every field the scripts read is in the schema the binary embeds; their
    # order is the env's observation order, which the bitwise replay of this
    # log in test_gym_env checks value by value.
    assert set(STATE_FIELDS) <= props
    assert OBS_FIELDS == RUST_OBS_FIELDS and len(OBS_FIELDS) == OBS_DIM
    env = RecoveryEnv(ROOT / "mjcf" / "robot.xml")
    obs, info = env.reset(seed=3)
    assert [info[k] for k in OBS_FIELDS] == obs.tolist()


def test_the_paper_columns_of_compare_are_paper_table2(shellflip, tmp_path):
    n = 10
    flat = SynthEpisode(seed=1, obs=np.zeros((n, 7)), action=np.zeros(n), reward=np.zeros(n), end="truncated")
    files = [write_log(tmp_path / f"{c}.mcap", c, [flat]) for c in PAPER_TABLE2]
    out = run([shellflip, "compare", *files]).stdout
    printed = [line.split()[1:] for line in out.splitlines() if line.startswith("  paper")]
    # Adjustment time, swing periods, push adjustment time, tolerance relative to DDPG's.
    precision = (2, 1, 2, 2)
    expected = [[f"{v[k]:.{p}f}" for v in PAPER_TABLE2.values()] for k, p in enumerate(precision)]
    assert printed == expected
    assert table2.PAPER is PAPER_TABLE2
    assert list(PAPER_TABLE2) == ["pid", "lqr", "ddpg"]


def test_hysteresis_and_standard_push_are_the_rust_sides(shellflip, swing_log):
    # The swing periods table2.py counts with the shared hysteresis are compare's.
    ours = table2.table2([read_run(swing_log)])["runs"][0]["swing_periods"]
    theirs = json.loads(run([shellflip, "compare", swing_log, "--json"]).stdout)["runs"][0]["swing_periods"]
    assert ours == theirs and table2.ROLL_HYSTERESIS == ROLL_HYSTERESIS == 0.05
    env = RecoveryEnv(ROOT / "mjcf" / "robot.xml", task="push")
    assert env.config["push"] == STANDARD_PUSH == {"force_n": 10.0, "start_s": 1.0, "duration_s": 0.2}
