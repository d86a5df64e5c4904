"""A recorded run read back from its MCAP file: the data every report and rerun needs.

Only the recording is used: the line and train documents, the reference profile, the plant's
state and the controller's commands (by step), the plan/train/control status. A truncated file
(the recorder was killed) is read up to its last complete chunk and says so in `warnings`.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from metro_ato.errors import MetroAtoError
from metro_ato.io.documents import line_from_text, train_from_text
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.profile import PROFILE_FIELDS, SpeedProfile
from metro_ato.recording.reader import RecordingReader

STATE_FIELDS = ("step", "t_s", "s_m", "v_mps", "a_mps2", "traction_n", "braking_n",
                "actuator_mps2", "s_measured_m", "v_measured_mps", "emergency")
COMMAND_FIELDS = ("step", "t_s", "a_cmd_mps2", "s_ref_m", "v_ref_mps", "status")


@dataclass
class RecordedRun:
    path: str
    vehicle: Vehicle | None = None
    line: Line | None = None
    profile: SpeedProfile | None = None
    safety_limit: np.ndarray | None = None          # rows (s, fixed, ebi, safety)
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, len(STATE_FIELDS))))
    commands: np.ndarray = field(default_factory=lambda: np.zeros((0, len(COMMAND_FIELDS))))
    plan_status: dict[str, Any] = field(default_factory=dict)
    train_status: list[dict[str, Any]] = field(default_factory=list)
    control_status: dict[str, Any] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)  # train/ and control/events
    counts: dict[str, int] = field(default_factory=dict)
    truncated: bool = False
    warnings: list[str] = field(default_factory=list)
    run_ids: set[str] = field(default_factory=set)  # the run ids the statuses carry

    @property
    def run_id(self) -> str:
        """The run's id ('' for a recording without one)."""
        return min(self.run_ids) if self.run_ids else ""

    def column(self, table: str, name: str) -> np.ndarray:
        fields = STATE_FIELDS if table == "state" else COMMAND_FIELDS
        data = self.states if table == "state" else self.commands
        return data[:, fields.index(name)]


def _rows(msg: Any, fields: tuple[str, ...], topic: str) -> np.ndarray:
    dims = msg.layout.dim
    if len(dims) != 2 or dims[1].label != ",".join(fields):
        raise MetroAtoError(f"{topic}: recorded layout {[d.label for d in dims]} does not match "
                            f"the contract ({','.join(fields)})")
    return np.asarray(msg.data, dtype=float).reshape(int(dims[0].size), int(dims[1].size))


def _json(msg: Any, topic: str, path: str) -> dict[str, Any]:
    """A recorded JSON status or event; a garbled one is a clear error naming the topic."""
    try:
        value = json.loads(msg.data)
    except (ValueError, RecursionError) as exc:
        raise MetroAtoError(f"{path}: {topic}: a recorded message is not valid JSON "
                            f"({str(exc)[:80]}): expected a JSON object") from None
    if not isinstance(value, dict):
        raise MetroAtoError(f"{path}: {topic}: a recorded message is {type(value).__name__}, "
                            "expected a JSON object")
    return value


def _suffix(topic: str) -> str:
    """'/train1/train/state' -> 'train/state' (any namespace)."""
    parts = topic.strip("/").split("/")
    return "/".join(parts[-2:]) if len(parts) >= 2 else parts[-1]


def load_recorded_run(path: str) -> RecordedRun:
    reader = RecordingReader(path)
    run = RecordedRun(path=str(path), truncated=reader.truncated)
    states, commands = {}, {}
    for m in reader.messages():
        key = _suffix(m.topic)
        run.counts[m.topic] = run.counts.get(m.topic, 0) + 1
        msg = m.msg
        if key == "line/description":
            run.line = line_from_text(msg.data, f"{path}:{m.topic}")
        elif key == "line/vehicle":
            run.vehicle = train_from_text(msg.data, f"{path}:{m.topic}")
        elif key == "line/safety_limit":
            run.safety_limit = _rows(msg, ("s_m", "fixed_mps", "ebi_mps", "safety_mps"), m.topic)
        elif key == "plan/profile":
            rows = _rows(msg, PROFILE_FIELDS, m.topic)
            run.profile = SpeedProfile.from_arrays(dict(zip(PROFILE_FIELDS, rows.T)))
        elif key == "plan/status":
            run.plan_status = _json(msg, m.topic, path)
        elif key == "train/status":
            run.train_status.append(_json(msg, m.topic, path))
        elif key == "control/status":
            run.control_status = _json(msg, m.topic, path)
        elif key in ("train/events", "control/events"):
            run.events.append({"topic": key, **_json(msg, m.topic, path)})
        elif key == "train/state":
            row = _rows(msg, STATE_FIELDS, m.topic)[0]
            states[int(row[0])] = row       # the last state published for a step wins
        elif key == "train/command":
            row = _rows(msg, COMMAND_FIELDS, m.topic)[0]
            commands.setdefault(int(row[0]), row)  # lockstep applies the first one
    for status in [run.plan_status, run.control_status, *run.train_status]:
        if isinstance(status.get("run_id"), str):
            run.run_ids.add(status["run_id"])
    run.warnings = list(reader.warnings)
    if len(run.run_ids) > 1:
        run.warnings.append(f"the recording holds the messages of {len(run.run_ids)} runs "
                            f"({', '.join(sorted(run.run_ids))}): it mixes runs")
    if states:
        run.states = np.array([states[k] for k in sorted(states)])
    if commands:
        run.commands = np.array([commands[k] for k in sorted(commands)])
    return run
