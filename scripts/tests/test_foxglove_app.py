"""The logs in Foxglove Studio's real web app: nothing rejected, every channel listed, panels drawn.

``scripts/foxglove/open-in-studio.js`` hosts the prebuilt app of the pinned
``@foxglove/studio-base`` (1.48) on 127.0.0.1, opens each file as a remote file with
docs/foxglove-layout.json in headless Chromium, and reports the Problems list, the Topics list
and pixel statistics of every panel's screenshot. Cases: an eval log of every controller, three
eval logs merged into one file (Studio 1.48 opens one file at a time), a train.mcap, and a
control — the pid log with its state schema put back to the type-array form Studio rejected —
which shows that an empty plot fails the pixel check.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT, run
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

FOXGLOVE = ROOT / "scripts" / "foxglove"
CHROMIUM = "/usr/bin/chromium"
CONTROLLERS = ("pid", "lqr", "energy", "swing", "bangbang", "mpc", "ddpg")
PLOTS = ("Plot!roll", "Plot!action", "Plot!rate")
#: Fraction of a plot panel's pixels in saturated colour: the legend's swatches alone give
#: about 0.002, a drawn curve several times that (measured: 0.008–0.013 for one episode).
PLOT_COLORED = 0.005
#: Fraction of the 3D panel's pixels in the shell's orange: about 0.0002 without the robot
#: (label anti-aliasing), 0.05–0.1 with it.
SHELL_ORANGE = 0.01
#: Fraction of the 3D panel's pixels in the terrain's green: none on the plane of the other
#: tasks (its grey is unsaturated), much of the panel where the terrain is drawn.
TERRAIN_GREEN = 0.05


def topics_of(path: Path) -> set[str]:
    with path.open("rb") as f:
        return {c.topic for c in make_reader(f).get_summary().channels.values()}


def merge(paths: list[Path], out: Path, replace_schema: dict[str, bytes] | None = None) -> Path:
    """Every channel and message of ``paths`` in one MCAP file, in log-time order; a schema
    named in ``replace_schema`` gets that text instead of its own."""
    replace_schema = replace_schema or {}
    messages = []
    with out.open("wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start()
        for p in paths:
            with p.open("rb") as src:
                reader = make_reader(src)
                summary = reader.get_summary()
                ids = {}
                for cid, ch in summary.channels.items():
                    s = summary.schemas[ch.schema_id]
                    sid = w.register_schema(s.name, s.encoding, replace_schema.get(s.name, s.data))
                    ids[cid] = w.register_channel(ch.topic, ch.message_encoding, sid, ch.metadata)
                for _, ch, m in reader.iter_messages(log_time_order=False):
                    messages.append((m.log_time, ids[ch.id], m.publish_time, m.data))
        messages.sort(key=lambda m: m[:2])
        for seq, (log_time, cid, publish_time, data) in enumerate(messages):
            w.add_message(cid, log_time=log_time, data=data, publish_time=publish_time, sequence=seq)
        w.finish()
    return out


@pytest.fixture(scope="session")
def studio(shellflip, train_run, tmp_path_factory) -> dict[str, dict]:
    """What Studio showed for each case, by case name (one browser for all of them)."""
    node = shutil.which("node")
    if node is None or not Path(CHROMIUM).is_file():
        pytest.fail("node or chromium missing: run scripts/setup.sh")
    if not (FOXGLOVE / "node_modules" / "puppeteer-core").is_dir():
        pytest.fail("scripts/foxglove/node_modules is missing: run scripts/setup.sh")
    d = tmp_path_factory.mktemp("studio")
    mjcf = ROOT / "mjcf" / "robot.xml"
    files = {}
    for c in CONTROLLERS:
        policy = ["--policy", train_run] if c == "ddpg" else []
        files[c] = d / f"{c}.mcap"
        run([shellflip, "eval", mjcf, "--controller", c, *policy, "--episodes", 1, "--push", 10,
             "--log", files[c], "--json"])
    # The terrain task on stairs: the episode's own ground in the scene.
    stairs = d / "stairs.json"
    stairs.write_text(json.dumps({"kinds": {"rough": 0, "stones": 0, "stairs": 1, "slope": 0}}))
    files["terrain"] = d / "terrain.mcap"
    run([shellflip, "eval", mjcf, "--controller", "swing", "--terrain", stairs, "--episodes", 1,
         "--seed", 3, "--log", files["terrain"], "--json"])
    merge([files["pid"], files["lqr"], files["ddpg"]], d / "overlay.mcap")
    shutil.copy(train_run / "train.mcap", d / "train.mcap")
    rejected = json.dumps({"title": "shellflip.State", "type": "object", "properties": {
        "t": {"type": "number"}, "phi_unwrapped": {"type": ["number", "null"]}}}).encode()
    merge([files["pid"]], d / "control.mcap", replace_schema={"shellflip.State": rejected})
    # The app measures the panels until these are met (or 90 s pass): the control's plots stay
    # blank, so it waits only for its events, which do draw, to know the file was loaded.
    drawn = {p: ["colored", PLOT_COLORED] for p in PLOTS} | {"3D!shellflip": ["shell_orange", SHELL_ORANGE]}
    cases = [{"name": n, "file": f"{n}.mcap", "ready": drawn} for n in (*CONTROLLERS, "overlay", "train")]
    cases.append({"name": "terrain", "file": "terrain.mcap",
                  "ready": drawn | {"3D!shellflip": ["terrain_green", TERRAIN_GREEN]}})
    cases.append({"name": "control", "file": "control.mcap",
                  "ready": {"StateTransitions!events": ["colored", 0.01]}})
    (d / "cases.json").write_text(json.dumps(cases))
    proc = subprocess.run(
        [node, FOXGLOVE / "open-in-studio.js", "--chromium", CHROMIUM, "--files", d,
         "--layout", ROOT / "docs" / "foxglove-layout.json", "--cases", d / "cases.json", "--shots", d / "shots"],
        capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = {r["name"]: r for r in map(json.loads, proc.stdout.splitlines())}
    for r in results.values():
        r["expected_topics"] = sorted(topics_of(d / r["file"]))
    (d / "results.json").write_text(json.dumps(results, indent=1))
    return results


def panel(result: dict, panel_id: str) -> dict:
    return next(p for p in result["panels"] if p["id"] == panel_id)


FILES = (*CONTROLLERS, "overlay", "train", "terrain")


@pytest.mark.parametrize("name", FILES)
def test_studio_reports_no_problem(studio, name):
    r = studio[name]
    assert "host_error" not in r, r.get("host_error")
    assert r["problems"] == [] and r["no_problems_found"], r["problems"]


@pytest.mark.parametrize("name", FILES)
def test_every_channel_is_listed_under_topics(studio, name):
    r = studio[name]
    assert sorted(r["topics"]) == r["expected_topics"]


@pytest.mark.parametrize("name", FILES)
def test_the_plots_and_the_robot_are_drawn(studio, name):
    r = studio[name]
    for p in PLOTS:
        assert panel(r, p)["colored"] > PLOT_COLORED, (p, panel(r, p))
    assert panel(r, "3D!shellflip")["shell_orange"] > SHELL_ORANGE, panel(r, "3D!shellflip")


def test_the_terrain_is_drawn_where_the_task_has_one(studio):
    assert panel(studio["terrain"], "3D!shellflip")["terrain_green"] > TERRAIN_GREEN
    for name in CONTROLLERS:
        assert panel(studio[name], "3D!shellflip")["terrain_green"] < TERRAIN_GREEN / 10, name


def test_the_events_panel_draws_transitions(studio):
    """The state-transition panel draws the event kinds of the pid run as coloured bands."""
    assert panel(studio["pid"], "StateTransitions!events")["colored"] > 0.01


def test_the_overlay_lists_three_controllers(studio):
    topics = set(studio["overlay"]["topics"])
    for c in ("pid", "lqr", "ddpg"):
        assert {f"/{c}/state", f"/{c}/event", f"/{c}/tf", f"/{c}/scene"} <= topics


def test_a_rejected_schema_is_reported_and_its_plots_stay_blank(studio):
    """The control: the check sees what Studio dropped, and a blank plot fails the pixel test."""
    r = studio["control"]
    assert any("Unsupported type" in p and "/pid/state" in p for p in r["problems"]), r["problems"]
    assert "/pid/state" not in r["topics"]
    for p in PLOTS:
        assert panel(r, p)["colored"] < PLOT_COLORED, (p, panel(r, p))
    # (Its 3D panel is not checked: Studio also drops messages read together with the rejected
    # channel's — "Received message on channel 1 without prior channel info" — the scene among them.)
