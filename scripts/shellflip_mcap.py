"""Reads shellflip's MCAP logs back into episodes, for the offline scripts.

One sequential pass over the file (no index needed), so a log cut off mid-way
(a crashed or interrupted run) still yields every episode that completed
before the cut. The layout read here is docs/foxglove.md's:

- metadata ``shellflip`` (controller, seed, model_sha256, program_version,
  mujoco_version, edge_angle, parameters as JSON) and, in eval files, a final
  ``shellflip.summary`` (push_tolerance_n; worst_tolerance as JSON when
  ``eval --tolerance worst`` ran, absent otherwise and in older files);
- ``/{controller}/state``: one JSON message per 50 Hz control step;
- ``/{controller}/event``: episode_start (seed, a decimal string — older files
  have a number; push, absent or null when none; ground, the terrain task's, absent
  on the other tasks), push_start, push_end and
  exactly one terminal event per episode: recovered (since), truncated or unstable;
- ``/train/episode`` in training files;
- the attachment ``robot.xml``.

Every problem a user can cause (wrong file, not a shellflip log, nothing
complete in it) is a :class:`LogError` whose message is one line; scripts
turn it into ``error: …`` and exit status 2 through :func:`run_cli`.
"""

from __future__ import annotations

import json
import os
import struct
import sys

# The scripts' linear algebra is many small matrices (FQE's bootstrap); OpenBLAS
# threads make that tens of times slower on a busy machine. Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import zstandard
from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Attachment, Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from shellflip import OBS_FIELDS

#: Fields of a ``/{c}/state`` message: the time, the observation in the order
#: the networks see it (:data:`OBS_FIELDS`, ``Observation::to_array``'s, from
#: the Rust side), then what the controller did and got.
STATE_FIELDS = ("t", *OBS_FIELDS, "action", "reward")
#: Per-step effort fields, absent (read as NaN) in logs written before they were
#: recorded: the step's actuator energy (J) and its largest |hip torque| (N·m).
EFFORT_FIELDS = ("actuator_energy", "peak_hip_torque")
#: Event kinds that end an episode.
TERMINAL_KINDS = ("recovered", "truncated", "unstable")
#: Keys the ``shellflip`` metadata record must have for the scripts to work.
REQUIRED_METADATA = ("controller", "edge_angle")


class LogError(Exception):
    """A problem with the user's input, reported as one line (``error: …``, exit 2)."""


@dataclass
class Episode:
    """One episode of a log: its per-step arrays, its events and how it ended."""

    #: Episode number in its batch (the ``episode`` field of its messages).
    index: int
    #: Seed its reset was drawn from.
    seed: int
    #: The push of this episode (``force_n``, ``start_s``, ``duration_s``) or None.
    push: dict | None
    #: Per control step, one array per name in :data:`STATE_FIELDS` (and, in a log of
    #: the joints action mode, ``joints``: the eight servo targets, an (n, 8) array).
    states: dict[str, np.ndarray]
    #: The episode's events in the order logged.
    events: list[dict]
    #: The terrain task's ground of the episode (``kind`` and the parameters it was drawn
    #: with, docs/task.md), or None on the other tasks and in older files.
    ground: dict | None = None

    @property
    def t(self) -> np.ndarray:
        """Sim time of each control step within the episode (s)."""
        return self.states["t"]

    @property
    def end(self) -> str:
        """How the episode ended: recovered, truncated or unstable."""
        return next(e["kind"] for e in self.events if e["kind"] in TERMINAL_KINDS)

    @property
    def recovered_since(self) -> float | None:
        """Start of the recovered hold window (s), if the episode recovered."""
        return next((e["since"] for e in self.events if e["kind"] == "recovered"), None)

    @property
    def unstable(self) -> bool:
        """The episode ended on unstable physics."""
        return any(e["kind"] == "unstable" for e in self.events)

    def observations(self) -> np.ndarray:
        """The observations as an (n, 7) array in the networks' order (:data:`OBS_FIELDS`)."""
        return np.column_stack([self.states[k] for k in OBS_FIELDS])


@dataclass
class Run:
    """Everything the scripts use from one MCAP file."""

    path: Path
    #: Controller name, also the topic prefix.
    controller: str
    #: The ``shellflip`` metadata record as written (strings).
    metadata: dict[str, str]
    #: Roll angle at which the shell's edge touches the ground (rad).
    edge_angle: float
    #: The run's parameters (the metadata's ``parameters`` JSON), {} if absent.
    parameters: dict
    #: Complete episodes in the order they appear in the file.
    episodes: list[Episode]
    #: From ``shellflip.summary``; None when not searched or the summary is missing.
    push_tolerance_n: float | None
    #: From ``shellflip.summary``: the worst-case tolerance as ``eval --json`` prints it
    #: (force_n, time_s, direction, search, curve); None when not searched (or an older file).
    worst_tolerance: dict | None
    #: The file ended before its footer (cut off); only complete episodes were kept.
    truncated: bool
    #: Episodes that started but did not end in the readable part of the file.
    incomplete_episodes: int
    #: ``/train/episode`` messages of a training log, in order.
    train_episodes: list[dict] = field(default_factory=list)
    #: The MJCF attached as ``robot.xml``, if present.
    robot_xml: bytes | None = None

    @property
    def plain(self) -> list[Episode]:
        """The episodes without a push."""
        return [e for e in self.episodes if e.push is None]

    @property
    def pushed(self) -> list[Episode]:
        """The episodes with a push."""
        return [e for e in self.episodes if e.push is not None]

    @property
    def task(self) -> str:
        """The task the episodes were drawn from (``nominal`` or ``randomized``):
        the parameters' ``task``, else ``randomized`` when the environment had
        randomization ranges, else ``nominal`` (logs older than the randomized task)."""
        if isinstance(self.parameters.get("task"), str):
            return self.parameters["task"]
        env = self.parameters.get("env")
        randomized = isinstance(env, dict) and isinstance(env.get("randomization"), dict)
        return "randomized" if randomized else "nominal"

    def label(self) -> str:
        """A short name for tables and legends: the controller, and the file's
        stem when that is not just the controller's name."""
        stem = self.path.stem
        return self.controller if stem == self.controller else f"{self.controller} ({stem})"


# Errors a cut-off or damaged file raises while being streamed.
# (lz4's frame decoder raises RuntimeError.)
_READ_ERRORS = (McapError, struct.error, zstandard.ZstdError, EOFError, ValueError, RuntimeError)


class _EpisodeBuilder:
    """Collects one episode's messages while the file is streamed."""

    def __init__(self, index: int):
        self.index = index
        self.start: dict | None = None
        self.rows: list[dict] = []
        self.events: list[dict] = []

    def complete(self) -> bool:
        return (
            self.start is not None
            and bool(self.rows)
            and any(e["kind"] in TERMINAL_KINDS for e in self.events)
        )

    def build(self) -> Episode:
        states = {k: np.array([r[k] for r in self.rows], dtype=float) for k in STATE_FIELDS}
        for k in EFFORT_FIELDS:
            states[k] = np.array([r.get(k) for r in self.rows], dtype=float)
        if self.rows and "joints" in self.rows[0]:
            # The joints action mode's eight servo targets per step: an (n, 8) array.
            states["joints"] = np.array([r["joints"] for r in self.rows], dtype=float)
        return Episode(
            index=self.index,
            seed=int(self.start["seed"]),
            push=self.start.get("push"),
            states=states,
            events=self.events,
            ground=self.start.get("ground"),
        )


def read_run(path: str | Path) -> Run:
    """Reads one shellflip MCAP file; raises :class:`LogError` (one line) if it cannot."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: {'not a file' if path.exists() else 'no such file'}")
    metadata: dict[str, str] | None = None
    summary: dict[str, str] = {}
    robot_xml = None
    topics: dict[int, str] = {}
    messages: list[tuple[str, bytes]] = []
    cut = False
    try:
        f = path.open("rb")
    except OSError as e:
        raise LogError(f"{path}: cannot read ({e.strerror})") from None
    with f:
        try:
            for record in StreamReader(f, record_size_limit=1 << 31).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    messages.append((topics.get(record.channel_id, ""), record.data))
                elif isinstance(record, Metadata):
                    if record.name == "shellflip":
                        metadata = dict(record.metadata)
                    elif record.name == "shellflip.summary":
                        summary = dict(record.metadata)
                elif isinstance(record, Attachment) and record.name == "robot.xml":
                    robot_xml = record.data
        except InvalidMagic:
            raise LogError(f"{path}: not an MCAP file") from None
        except _READ_ERRORS:
            if metadata is None and not messages:
                raise LogError(f"{path}: not an MCAP file (or damaged before any record)") from None
            cut = True
    if metadata is None:
        raise LogError(f"{path}: no 'shellflip' metadata record (not a shellflip log?)")
    missing = [k for k in REQUIRED_METADATA if k not in metadata]
    if missing:
        raise LogError(f"{path}: 'shellflip' metadata lacks {', '.join(missing)}")
    controller = metadata["controller"]
    try:
        edge_angle = float(metadata["edge_angle"])
        parameters = json.loads(metadata["parameters"]) if "parameters" in metadata else {}
        tolerance = summary.get("push_tolerance_n", "null")
        push_tolerance_n = None if tolerance == "null" else float(tolerance)
        worst = summary.get("worst_tolerance")
        worst_tolerance = None if worst is None else json.loads(worst)
    except ValueError as e:
        raise LogError(f"{path}: malformed 'shellflip' metadata ({e})") from None

    state_topic, event_topic = f"/{controller}/state", f"/{controller}/event"
    builders: list[_EpisodeBuilder] = []  # in the order the episodes first appear
    latest: dict[int, _EpisodeBuilder] = {}  # episode number → its latest episode
    train_episodes = []

    def current(index: int, new: bool = False) -> _EpisodeBuilder:
        if new or index not in latest:
            latest[index] = _EpisodeBuilder(index)
            builders.append(latest[index])
        return latest[index]

    try:
        for topic, data in messages:
            if topic == state_topic:
                row = json.loads(data)
                current(int(row["episode"])).rows.append(row)
            elif topic == event_topic:
                event = json.loads(data)
                b = current(int(event["episode"]))
                if event["kind"] == "episode_start":
                    if b.start is not None:
                        # The same episode number again (training logs): a new episode.
                        b = current(b.index, new=True)
                    b.start = event
                b.events.append(event)
            elif topic == "/train/episode":
                train_episodes.append(json.loads(data))
    except (ValueError, KeyError, TypeError) as e:
        raise LogError(f"{path}: malformed message on {topic} ({e!r})") from None

    episodes = [b.build() for b in builders if b.complete()]
    incomplete = len(builders) - len(episodes)
    if not episodes and not train_episodes:
        why = "the file is cut off before the first episode ended" if cut else "it has no episodes"
        raise LogError(f"{path}: no complete episode on {state_topic} ({why})")
    return Run(
        path=path,
        controller=controller,
        metadata=metadata,
        edge_angle=edge_angle,
        parameters=parameters,
        episodes=episodes,
        push_tolerance_n=push_tolerance_n,
        worst_tolerance=worst_tolerance,
        truncated=cut,
        incomplete_episodes=incomplete,
        train_episodes=train_episodes,
        robot_xml=robot_xml,
    )


def read_runs(paths: list[str | Path]) -> list[Run]:
    """Reads several files, warning on stderr about any cut-off file."""
    runs = [read_run(p) for p in paths]
    for run in runs:
        if run.truncated or run.incomplete_episodes:
            print(
                f"warning: {run.path}: {'cut off; ' if run.truncated else ''}"
                f"{run.incomplete_episodes} incomplete episode(s) skipped, "
                f"{len(run.episodes)} complete",
                file=sys.stderr,
            )
    return runs


def run_cli(main: Callable[[], int | None]) -> None:
    """Runs a script's ``main``: a :class:`LogError` becomes ``error: …`` on stderr and exit 2."""
    try:
        code = main()
        sys.stdout.flush()
    except LogError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except BrokenPipeError:
        # The reader of stdout went away (`… | head`): not an error of ours.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(0)
    sys.exit(code or 0)
