"""Foxglove's own JSON Schema loader accepts every schema the logs embed, in seconds.

``scripts/foxglove/parse-schemas.js`` runs ``parseJsonSchema`` — the function Foxglove Studio
uses to load a ``jsonschema`` channel, cut out of the pinned ``@foxglove/studio-base`` bundle —
on the channels of real logs written by the binary, and decodes their first messages the way
Studio does. The constructs Studio 1.48 rejected are fed to it too, so the check can fail.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[2]
FOXGLOVE = ROOT / "scripts" / "foxglove"


def node() -> str:
    """The machine's Node.js, with the packages scripts/setup.sh installs."""
    exe = shutil.which("node")
    if exe is None:
        pytest.fail("node not found (Node.js comes with the machine; scripts/setup.sh needs it)")
    if not (FOXGLOVE / "node_modules" / "@foxglove" / "studio-base" / "assets" / "index.js").is_file():
        pytest.fail("scripts/foxglove/node_modules is missing: run scripts/setup.sh")
    return exe


def channels_of(path: Path, per_channel: int = 40) -> list[dict]:
    """Every channel of ``path`` with its schema and its first ``per_channel`` messages."""
    out: dict[int, dict] = {}
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for cid, ch in summary.channels.items():
            schema = summary.schemas[ch.schema_id]
            out[cid] = {"topic": ch.topic, "schemaName": schema.name, "schema": schema.data.decode(),
                        "messages": []}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            msgs = out[channel.id]["messages"]
            if len(msgs) < per_channel:
                msgs.append(message.data.decode())
    return list(out.values())


def foxglove_load(channels: list[dict]) -> dict[str, dict]:
    """Foxglove's loader on ``channels``: topic → {ok, error, messages (decoded)}."""
    proc = subprocess.run([node(), FOXGLOVE / "parse-schemas.js"], input=json.dumps(channels),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return {r["topic"]: r for r in map(json.loads, proc.stdout.splitlines())}


def test_the_embedded_foxglove_schemas_are_the_packages():
    """src/log/foxglove-schemas/ is @foxglove/schemas' text, unchanged (no hand-written copy)."""
    proc = subprocess.run([node(), FOXGLOVE / "export-schemas.js", "--check"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for name in ("FrameTransforms", "SceneUpdate"):
        text = json.loads((ROOT / "src" / "log" / "foxglove-schemas" / f"{name}.json").read_text())
        assert text["title"] == f"foxglove.{name}"


def test_foxglove_loads_every_channel_of_an_eval_log(swing_log):
    channels = channels_of(swing_log)
    loaded = foxglove_load(channels)
    assert set(loaded) == {"/swing/state", "/swing/event", "/swing/tf", "/swing/scene"}
    for topic, r in loaded.items():
        assert r["ok"], f"{topic}: {r['error']}"
        assert r["messages"], topic
    # The seeds reach JavaScript exactly: as decimal strings, equal to what Python reads.
    starts = [m for m in loaded["/swing/event"]["messages"] if m["kind"] == "episode_start"]
    assert starts and all(isinstance(m["seed"], str) for m in starts)
    assert any(int(m["seed"]) > 2**53 for m in starts)
    from shellflip_mcap import read_run
    assert [int(m["seed"]) for m in starts] == [e.seed for e in read_run(swing_log).episodes][:len(starts)]
    # The push is there only in pushed episodes (4 of 8), as an object.
    assert sum("push" in m for m in starts) == 4 and len(starts) == 8
    assert all(isinstance(m["push"]["force_n"], float | int) for m in starts if "push" in m)
    for m in loaded["/swing/state"]["messages"]:
        assert isinstance(m["phi_unwrapped"], float | int)
    entities = loaded["/swing/scene"]["messages"][0]["entities"]
    assert any(e["triangles"] for e in entities), "the shell mesh is in the scene"


def test_foxglove_loads_every_channel_of_a_training_log(train_run):
    loaded = foxglove_load(channels_of(train_run / "train.mcap"))
    assert set(loaded) == {"/ddpg/state", "/ddpg/event", "/ddpg/tf", "/ddpg/scene", "/train/episode"}
    for topic, r in loaded.items():
        assert r["ok"], f"{topic}: {r['error']}"
        assert r["messages"], f"{topic} has no message"


def object_with(field: dict) -> dict:
    return {"title": "t", "type": "object", "properties": {"a": {"type": "number"}, "f": field}}


@pytest.mark.parametrize("schema,says", [
    (object_with({"type": ["number", "null"]}), 'Unsupported type ["number","null"] for f'),
    ({"title": "shellflip.Event", "oneOf": [{"type": "object", "properties": {}}]},
     'Expected "type": "object" for schema shellflip.Event'),
    (object_with({"oneOf": [{"type": "null"}, {"type": "object", "properties": {}}]}),
     "oneOf alternatives must have number values"),
    (object_with({"type": "array", "items": {"type": "object"}}), "Cannot convert undefined or null to object"),
    (object_with({"type": "null"}), "Unsupported type"),
])
def test_foxglove_rejects_what_studio_dropped(schema, says):
    """The constructs the logs had before, which Studio dropped whole channels for."""
    r = foxglove_load([{"topic": "/x", "schemaName": schema["title"], "schema": json.dumps(schema)}])["/x"]
    assert not r["ok"] and says in r["error"], r


def test_a_large_integer_number_is_rounded_by_javascript_but_a_string_is_not():
    """Why seeds are strings: the same u64 as a JSON number loses its last digits in Foxglove."""
    schema = {"title": "t", "type": "object", "properties": {"n": {"type": "integer"}, "s": {"type": "string"}}}
    seed = 3203889483597872772
    r = foxglove_load([{"topic": "/x", "schemaName": "t", "schema": json.dumps(schema),
                        "messages": [json.dumps({"n": seed, "s": str(seed)})]}])["/x"]
    (m,) = r["messages"]
    assert m["s"] == str(seed)
    assert m["n"] != seed


def test_the_layout_plots_every_controller_the_binary_has(shellflip):
    """Each plot, the event panel and the 3D panel name every controller `eval` accepts."""
    r = subprocess.run([shellflip, "eval", ROOT / "mjcf" / "robot.xml", "--controller", "-"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "[possible values: " in r.stderr, r.stderr
    listed = r.stderr.split("[possible values: ")[1].split("]")[0]
    controllers = [c.strip() for c in listed.split(",")]
    assert "pid" in controllers and "ddpg" in controllers
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    panels = {k: v for k, v in layout["configById"].items() if "paths" in v}
    assert {"Plot!roll", "Plot!action", "Plot!rate", "StateTransitions!events"} <= set(panels)
    for name, config in panels.items():
        prefixes = sorted({p["value"].split("/")[1] for p in config["paths"]})
        assert prefixes == sorted(controllers), name
    scenes = set(layout["configById"]["3D!shellflip"]["topics"])
    assert scenes == {f"/{c}/scene" for c in controllers}
