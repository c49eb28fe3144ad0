"""An independent reader agrees: Python's ``mcap`` decodes every message the Rust
binary wrote, and each JSON message validates against the schema embedded in the file."""

from __future__ import annotations

import json
from collections import Counter

import jsonschema
from mcap.reader import make_reader
from mcap.records import Message, Metadata
from mcap.stream_reader import StreamReader

CHANNELS = {
    "/swing/state": "shellflip.State",
    "/swing/event": "shellflip.Event",
    "/swing/tf": "foxglove.FrameTransforms",
    "/swing/scene": "foxglove.SceneUpdate",
}


def test_every_message_decodes_and_validates_against_its_embedded_schema(swing_log):
    counts: Counter[str] = Counter()
    validators: dict[int, jsonschema.protocols.Validator] = {}
    with open(swing_log, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json"
            assert schema is not None and schema.encoding == "jsonschema"
            assert CHANNELS[channel.topic] == schema.name
            assert message.log_time == message.publish_time
            if schema.id not in validators:
                text = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(text)
                validators[schema.id] = jsonschema.Draft202012Validator(text)
            validators[schema.id].validate(json.loads(message.data))
            counts[channel.topic] += 1
    assert set(counts) == set(CHANNELS)
    assert counts["/swing/scene"] == 1
    assert counts["/swing/state"] == counts["/swing/tf"]


def test_metadata_attachment_and_episode_structure(swing_log, repo_root):
    with open(swing_log, "rb") as f:
        reader = make_reader(f)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = list(reader.iter_attachments())
    meta = metadata["shellflip"]
    for key in ("controller", "seed", "model_sha256", "program_version", "mujoco_version", "edge_angle",
                "parameters"):
        assert key in meta
    assert meta["controller"] == "swing"
    assert json.loads(meta["parameters"])["plan"]["episodes"] == 4
    assert metadata["shellflip.summary"] == {"push_tolerance_n": "null"}
    assert [(a.name, a.media_type) for a in attachments] == [("robot.xml", "application/xml")]
    assert attachments[0].data == (repo_root / "mjcf" / "robot.xml").read_bytes()

    # Each episode: episode_start first, exactly one terminal event last, states in between.
    events: dict[int, list[str]] = {}
    with open(swing_log, "rb") as f:
        for _, _channel, message in make_reader(f).iter_messages(topics=["/swing/event"], log_time_order=False):
            e = json.loads(message.data)
            events.setdefault(e["episode"], []).append(e["kind"])
    assert sorted(events) == list(range(8))
    for kinds in events.values():
        assert kinds[0] == "episode_start"
        assert sum(k in ("recovered", "truncated", "unstable") for k in kinds) == 1
        assert kinds[-1] in ("recovered", "truncated", "unstable")


def test_log_times_line_up_episode_slots(swing_log):
    """Episode k starts at k × 20 s of log time; t inside the message is the time in the episode."""
    with open(swing_log, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/swing/state"]):
            s = json.loads(message.data)
            assert message.log_time == s["episode"] * 20_000_000_000 + round(s["t"] * 1e9)


def test_a_cut_file_streams_up_to_the_cut(swing_log, tmp_path):
    data = swing_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    seen = 0
    with open(cut, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Metadata):
                    assert record.name == "shellflip"
                if isinstance(record, Message):
                    json.loads(record.data)
                    seen += 1
        except Exception:  # the stream ends mid-record: what came before is intact
            pass
    assert seen > 0
