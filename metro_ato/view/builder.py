"""The decoded view of a run, computed from its messages as they come (or as recorded).

`ViewBuilder.feed(topic, cdr, log_time_ns)` takes every message of one run in receive order
(the recorder's order) and returns the view messages it completes, as (view topic, JSON object,
log time):
- `view/train`, one per plant step: the state of step k with the command that answered it
  (sent once that command came; without one, once the plant is `REORDER_STEPS` further or the
  trip ended, with the last command, the one the plant holds), the speed and position errors,
  the limits at the train's position and the traction energy so far (Eq. 11-13, summed as
  `metrics.traction_energy_j` sums it: the force a state reports acted over the distance since
  the previous state); with `watch_train` off, only the sums are kept (the last state of a trip
  is shown all the same);
- `view/line` (the limits and the plan on one distance grid) and `view/plan` (the profile),
  whenever the limits or the profile arrive;
- `view/events`, one foxglove.Log entry per status, event and departure.
Trips of a service are told apart by the step counting again from the departure lead; a trip
on a new interval (a new `line/description`) continues `line_position_m` where the last trip
ended. Imports no rclpy.
"""
from __future__ import annotations

import bisect
import json
from typing import Any, Callable

import numpy as np

from metro_ato.errors import MessageError
from metro_ato.safety.limits import SpeedCurve
from metro_ato.view.cdr import TableReader, read_string
from metro_ato.view.topics import contract_suffix, view_topics

REORDER_STEPS = 5   # a state waits this many steps for its command (processes may reorder)
Output = tuple[str, dict[str, Any], int]
_STATE_FIELDS = ("step", "t_s", "s_m", "v_mps", "a_mps2", "actuator_mps2", "traction_n",
                 "braking_n", "emergency")
_END_STATES = ("arrived", "overrun", "stopped")
# foxglove.Log levels: 2 info, 3 warning, 4 error
_EVENT_LEVEL = {"commands-resumed": 2, "state-fresh": 2, "reference-recovered": 2,
                "watchdog-brake": 4, "atp-emergency-brake": 4, "controller-silent": 4,
                "profile-rejected": 4, "recovery-refused": 4}
_STATUS_LEVEL = {"failed": 4, "overrun": 3, "stopped": 3}


def limit_at(s_grid: list[float], v: list[float], s_m: float) -> float:
    """`SpeedCurve.at` for one position: the sample on the grid, else the lower neighbour."""
    return limits_at(s_grid, (v,), s_m)[0]


def limits_at(s_grid: list[float], curves, s_m: float) -> list[float]:
    """`limit_at` of several curves on one grid, with one search."""
    k = min(max(bisect.bisect_right(s_grid, s_m) - 1, 0), len(s_grid) - 2)
    if abs(s_m - s_grid[k]) <= 1e-9:
        return [v[k] for v in curves]
    j = k + 1
    return [v[k] if v[k] < v[j] else v[j] for v in curves]


def _log_entry(name: str, message: str, level: int, log_time_ns: int) -> dict[str, Any]:
    sec, nsec = divmod(log_time_ns, 1_000_000_000)
    return {"timestamp": {"sec": sec, "nsec": nsec}, "level": level, "message": message,
            "name": name, "file": "", "line": 0}


class ViewBuilder:
    """See the module docstring; `errors` counts the messages it could not read, by topic."""

    def __init__(self, namespace: str = "") -> None:
        topics = view_topics(namespace)
        self.train_topic, self.line_topic = topics["train"].name, topics["line"].name
        self.plan_topic, self.events_topic = topics["plan"].name, topics["events"].name
        self.errors: dict[str, int] = {}
        self._by_suffix: dict[str, Callable[[bytes, int], list[Output] | None]] = {
            "train/state": self._on_state, "train/command": self._on_command,
            "line/safety_limit": self._on_limits, "plan/profile": self._on_profile,
            "line/description": self._on_line_document, "train/depart": self._on_depart,
        }
        for suffix in ("plan/status", "train/status", "control/status"):
            self._by_suffix[suffix] = self._status_handler(suffix)
        for suffix in ("train/events", "control/events"):
            self._by_suffix[suffix] = self._event_handler(suffix)
        self._readers: dict[str, Callable[[bytes, int], list[Output] | None] | None] = {}
        # False: keep the sums, skip the records of the steps from here on (nobody watches, or
        # the server skips this step); the last state of a trip is shown all the same
        self.watch_train = True
        self._state_reader = TableReader("train/state")
        self._command_reader = TableReader("train/command")
        self._state_index: tuple[int, ...] = ()
        self._state_fields: tuple[str, ...] = ()
        self._command_index: tuple[int, ...] = ()
        self._command_fields: tuple[str, ...] = ()
        # s_m, safety_mps, fixed_mps, ebi_mps
        self._limits: tuple[list[float], list[float], list[float], list[float]] | None = None
        self._profile: dict[str, list[float]] | None = None
        self._pending: dict[int, tuple[dict[str, Any], int]] = {}
        self._last_command: bytes | None = None      # the CDR of the last command
        self._last_state: tuple[tuple[float, ...], float, int] | None = None
        self._shown_step: int | None = None
        self.trip = 0
        self._last_step: int | None = None
        self._last_s_m = 0.0
        self._energy_j = 0.0
        self._offset_m = 0.0
        self._line_document = b""
        self._trip_document = b""

    # -- dispatch ------------------------------------------------------------------------------
    def feed(self, topic: str, data: bytes, log_time_ns: int) -> list[Output] | None:
        """The view messages that `topic`'s message (raw CDR) completes, or None."""
        reader = self._readers.get(topic, False)
        if reader is False:
            reader = self.reader(topic)
        return None if reader is None else reader(data, log_time_ns)

    def reader(self, topic: str) -> Callable[[bytes, int], list[Output] | None] | None:
        """What `feed` does with `topic`'s messages, as one function (None: nothing): a message
        it cannot read becomes one log entry per topic, never an exception."""
        if topic in self._readers:
            return self._readers[topic]
        handler = self._by_suffix.get(contract_suffix(topic))
        if handler is None:
            self._readers[topic] = None
            return None
        errors, events_topic = self.errors, self.events_topic

        def read(data: bytes, log_time_ns: int) -> list[Output] | None:
            try:
                return handler(data, log_time_ns)
            except (MessageError, ValueError, KeyError) as exc:
                errors[topic] = errors.get(topic, 0) + 1
                if errors[topic] == 1:
                    return [(events_topic, _log_entry(
                        "view", f"{topic}: not shown in the view: {exc}", 3, log_time_ns),
                        log_time_ns)]
                return None
        self._readers[topic] = read
        return read

    def finish(self) -> list[Output]:
        """The states still waiting for their command, and the last state when it was not
        shown (at the end of a run)."""
        return self._flush(None) + self._last_record()

    # -- the train, step by step ---------------------------------------------------------------
    def _on_state(self, data: bytes, log_time_ns: int) -> list[Output] | None:
        row = self._state_reader.row(data)
        if self._state_reader.fields is not self._state_fields:
            self._state_fields = self._state_reader.fields
            self._state_index = tuple(self._state_fields.index(f) for f in _STATE_FIELDS)
        index = self._state_index
        step, s_m = int(row[index[0]]), row[index[2]]
        out = None
        if self._last_step is None or step < self._last_step:
            out = self._flush(None) + self._last_record()
            self._new_trip()
        if step <= 0:
            self._energy_j = 0.0
        else:
            self._energy_j += max(row[index[6]], 0.0) * (s_m - self._last_s_m)
        self._last_step, self._last_s_m = step, s_m
        self._last_state = (row, self._energy_j, log_time_ns)
        if not self.watch_train:
            return out
        self._pending[step] = (self._record(row, self._energy_j), log_time_ns)
        if len(self._pending) > 1:
            late = self._flush(step - REORDER_STEPS)
            if late:
                out = late if out is None else out + late
        return out

    def _record(self, row: tuple[float, ...], energy_j: float) -> dict[str, Any]:
        """The view of one state, with the command in force (the last one received)."""
        step_i, t_i, s_i, v_i, a_i, act_i, tr_i, br_i, em_i = self._state_index
        s_m, v_mps = row[s_i], row[v_i]
        a_cmd, s_ref, v_ref, status = self._command_values()
        record = {"trip": self.trip, "step": int(row[step_i]), "t_s": row[t_i], "s_m": s_m,
                  "v_mps": v_mps, "a_mps2": row[a_i], "actuator_mps2": row[act_i],
                  "traction_n": row[tr_i], "braking_n": row[br_i], "emergency": row[em_i],
                  "command_fresh": 0, "a_cmd_mps2": a_cmd, "v_ref_mps": v_ref,
                  "s_ref_m": s_ref, "command_status": status,
                  "speed_error_mps": v_mps - v_ref, "position_error_m": s_m - s_ref,
                  "energy_kJ": energy_j / 1e3, "line_position_m": self._offset_m + s_m,
                  "ref_line_position_m": self._offset_m + s_ref}
        limits = self._limits
        if limits is not None:
            limit, fixed, ebi = limits_at(limits[0], limits[1:], s_m)
            record["safety_limit_mps"] = limit
            record["line_limit_mps"] = fixed
            record["ebi_mps"] = ebi
            record["margin_mps"] = limit - v_mps
        return record

    def _command_values(self) -> tuple[float, float, float, float]:
        """(a_cmd, s_ref, v_ref, status) of the last command (zeros before the first)."""
        data = self._last_command
        if data is None:
            return 0.0, 0.0, 0.0, 0.0
        row = self._command_reader.row(data)
        if self._command_reader.fields is not self._command_fields:
            self._command_fields = self._command_reader.fields
            self._command_index = tuple(self._command_fields.index(f) for f in (
                "step", "a_cmd_mps2", "s_ref_m", "v_ref_mps", "status"))
        _, a_i, s_i, v_i, status_i = self._command_index
        return row[a_i], row[s_i], row[v_i], row[status_i]

    def _on_command(self, data: bytes, log_time_ns: int) -> list[Output] | None:
        self._last_command = data   # read when a record needs it
        if not self._pending:
            return None
        self._command_values()   # checks the command (and learns its layout)
        step = int(self._command_reader.row(data)[self._command_index[0]])
        pending = self._pending.pop(step, None)
        if pending is None:
            return None   # a command for a state already shown (or of no state)
        record, state_time_ns = pending
        a_cmd, s_ref, v_ref, status = self._command_values()
        record.update(command_fresh=1, a_cmd_mps2=a_cmd, v_ref_mps=v_ref, s_ref_m=s_ref,
                      command_status=status, speed_error_mps=record["v_mps"] - v_ref,
                      position_error_m=record["s_m"] - s_ref,
                      ref_line_position_m=self._offset_m + s_ref)
        return self._shown([(self.train_topic, record, state_time_ns)])

    def _flush(self, up_to_step: int | None) -> list[Output]:
        """Send the waiting states up to `up_to_step` (None: all) without their command."""
        due = sorted(k for k in self._pending if up_to_step is None or k <= up_to_step)
        return self._shown([(self.train_topic, *self._pending.pop(k)) for k in due])

    def _shown(self, out: list[Output]) -> list[Output]:
        if out:
            self._shown_step = out[-1][1]["step"]
        return out

    def _last_record(self) -> list[Output]:
        """The trip's last state, when it has not been shown (`watch_train` was off then):
        the end of a trip (its energy above all) reaches a viewer that skips steps."""
        if self._last_state is None or self._shown_step == self._last_step:
            return []
        row, energy_j, log_time_ns = self._last_state
        record = self._record(row, energy_j)
        command = self._last_command
        if command is not None and int(self._command_reader.row(command)[
                self._command_index[0]]) == self._last_step:
            record["command_fresh"] = 1
        return self._shown([(self.train_topic, record, log_time_ns)])

    def _new_trip(self) -> None:
        self.trip += 1
        if self.trip > 1 and self._line_document != self._trip_document:
            self._offset_m += self._last_s_m   # a new interval starts where the last ended
        self._trip_document = self._line_document
        self._energy_j = 0.0

    # -- latched data --------------------------------------------------------------------------
    def _on_line_document(self, data: bytes, log_time_ns: int) -> None:
        self._line_document = bytes(data)
        return None

    def _on_limits(self, data: bytes, log_time_ns: int) -> list[Output]:
        table = TableReader("line/safety_limit").table(data)
        columns = {f: [r[i] for r in table.rows] for i, f in enumerate(table.fields)}
        self._limits = (columns["s_m"], columns["safety_mps"], columns["fixed_mps"],
                        columns["ebi_mps"])
        return [self._line_view(log_time_ns)]

    def _on_profile(self, data: bytes, log_time_ns: int) -> list[Output]:
        table = TableReader("plan/profile").table(data)
        self._profile = {f: [r[i] for r in table.rows] for i, f in enumerate(table.fields)}
        out = [(self.plan_topic, dict(self._profile), log_time_ns)]
        if self._limits is not None:
            out.append(self._line_view(log_time_ns))
        return out

    def _line_view(self, log_time_ns: int) -> Output:
        s_lim, safety, fixed, ebi = (np.asarray(c, dtype=float) for c in self._limits)
        grid = s_lim
        plan_v = [None] * len(grid)
        if self._profile is not None:
            s_plan = np.asarray(self._profile["s_m"], dtype=float)
            v_plan = np.asarray(self._profile["v_mps"], dtype=float)
            rising = np.concatenate(([True], np.diff(s_plan) > 0))  # standstills: first sample
            s_plan, v_plan = s_plan[rising], v_plan[rising]
            grid = np.union1d(s_lim, s_plan[(s_plan >= s_lim[0]) & (s_plan <= s_lim[-1])])
            plan_v = np.interp(grid, s_plan, v_plan).tolist()
        curves = {name: SpeedCurve(s_lim, v).at(grid).tolist()
                  for name, v in (("safety_mps", safety), ("line_mps", fixed), ("ebi_mps", ebi))}
        return (self.line_topic, {"s_m": grid.tolist(), "plan_v_mps": plan_v, **curves},
                log_time_ns)

    # -- statuses and events -------------------------------------------------------------------
    def _json(self, suffix: str, data: bytes) -> dict[str, Any]:
        text = read_string(data, suffix)
        try:
            value = json.loads(text)
        except ValueError:
            raise MessageError(f"{suffix}: not JSON: {text[:80]!r}") from None
        if not isinstance(value, dict):
            raise MessageError(f"{suffix}: JSON {type(value).__name__}, expected an object")
        return value

    def _status_handler(self, suffix: str):
        def on_status(data: bytes, log_time_ns: int) -> list[Output]:
            status = self._json(suffix, data)
            state = str(status.get("state", "?"))
            out = (self._flush(None) + self._last_record()
                   if suffix == "train/status" and state in _END_STATES else [])
            text = f"{state}: {status.get('message', '')}".rstrip(": ")
            out.append((self.events_topic, _log_entry(suffix, text, _STATUS_LEVEL.get(state, 2),
                                                      log_time_ns), log_time_ns))
            return out
        return on_status

    def _event_handler(self, suffix: str):
        def on_event(data: bytes, log_time_ns: int) -> list[Output]:
            event = self._json(suffix, data)
            kind = str(event.get("event", "?"))
            where = ", ".join(f"{key} {event[key]:.6g}" for key in ("t_s", "s_m", "v_mps")
                              if isinstance(event.get(key), (int, float)))
            text = f"{kind}{f' ({where})' if where else ''}: {event.get('message', '')}"
            return [(self.events_topic, _log_entry(suffix, text, _EVENT_LEVEL.get(kind, 3),
                                                   log_time_ns), log_time_ns)]
        return on_event

    def _on_depart(self, data: bytes, log_time_ns: int) -> list[Output]:
        depart = self._json("train/depart", data)
        return [(self.events_topic, _log_entry(
            "train/depart", f"departure requested (trip {depart.get('trip', '?')})", 2,
            log_time_ns), log_time_ns)]
