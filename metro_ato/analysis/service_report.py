"""The KPIs of a recorded line service, from the MCAP file alone.

Per station: the arrival and departure deviation from the timetable and the stop error (the
plant's `arrival` and `departure` events); per section: the energy driven (traction work of
the recorded `train/state` rows of its leg, Eq. 11-13) and time against the plan (revision 0
of `plan/sections`, the timetable of `plan/journey`); the punctuality (share of arrivals
within +-5 s), the total energy against the plan, the re-plans made (`plan/status`) and
their latency. `trace` is the run decimated for the line plot.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from metro_ato.analysis.recorded_run import STATE_FIELDS
from metro_ato.errors import MetroAtoError
from metro_ato.io.documents import line_from_text
from metro_ato.recording.reader import RecordingReader
from metro_ato.view.cdr import TableReader, read_string, read_table

PUNCTUAL_S = 5.0
JOURNEY_FIELDS = ("leg", "journey", "direction", "start_m", "end_m", "departure_s",
                  "arrival_s", "min_dwell_s")
SECTION_FIELDS = ("revision", "leg", "direction", "departure_s", "energy_j", "t_s", "s_m",
                  "v_mps", "a_mps2", "mode")
_S, _V, _F, _T = (STATE_FIELDS.index(f) for f in ("s_m", "v_mps", "traction_n", "t_s"))


@dataclass
class ServiceRecording:
    """What a recording holds of a line service."""
    line_length_m: float = 0.0
    journey: np.ndarray | None = None
    planned: dict[int, np.ndarray] = field(default_factory=dict)   # leg -> rev-0 rows
    events: list[dict[str, Any]] = field(default_factory=list)
    statuses: list[dict[str, Any]] = field(default_factory=list)
    energy_j: dict[int, float] = field(default_factory=dict)
    trace: list[tuple[int, float, float, float]] = field(default_factory=list)  # leg, t, s, v
    states: int = 0
    arrived: bool = False


def _fields_match(fields: tuple[str, ...], expected: tuple[str, ...], topic: str) -> None:
    if fields != expected:
        raise MetroAtoError(f"{topic}: recorded layout {list(fields)} does not match the "
                            f"contract ({','.join(expected)})")


def _table(data: bytes, fields: tuple[str, ...], topic: str) -> np.ndarray:
    table = read_table(data, topic)
    _fields_match(table.fields, fields, topic)
    return np.asarray(table.rows, dtype=float).reshape(len(table.rows), len(fields))


def read_service(path: str, trace_every: int = 50) -> ServiceRecording:
    """Read a line service back from its MCAP file (the raw CDR read by `view.cdr`; /clock
    and `train/command` are skipped undecoded)."""
    rec = ServiceRecording()
    leg, last_step, prev = -1, None, None
    states: dict[str, TableReader] = {}
    for m in RecordingReader(path).messages(decode=False):
        key = "/".join(m.topic.strip("/").split("/")[-2:])
        data = m.data
        if key == "train/state":
            reader = states.get(m.topic)
            if reader is None:
                reader = states[m.topic] = TableReader(m.topic)
            known = reader.fields
            row = reader.row(data)
            if reader.fields is not known:   # a new layout was read: check its fields
                _fields_match(reader.fields, STATE_FIELDS, m.topic)
            step = int(row[0])
            if last_step is None or step < last_step:
                leg, prev = leg + 1, None
            last_step = step
            if prev is not None:
                rec.energy_j[leg] = rec.energy_j.get(leg, 0.0) + max(row[_F], 0.0) * (
                    row[_S] - prev[_S])
            prev = row
            if rec.states % trace_every == 0:
                rec.trace.append((leg, row[_T], row[_S], row[_V]))
            rec.states += 1
        elif key == "line/description":
            rec.line_length_m = line_from_text(read_string(data, m.topic),
                                               f"{path}:{m.topic}").length_m
        elif key == "plan/journey":
            rec.journey = _table(data, JOURNEY_FIELDS, m.topic)
        elif key == "plan/sections":
            rows = _table(data, SECTION_FIELDS, m.topic)
            for i in np.unique(rows[:, 1]).astype(int):
                part = rows[rows[:, 1] == i]
                if part[0, 0] == 0 and i not in rec.planned:
                    rec.planned[int(i)] = part
        elif key in ("train/events", "control/events", "plan/status", "train/status"):
            value = json.loads(read_string(data, m.topic))
            if key == "plan/status":
                rec.statuses.append(value)
            elif key == "train/status":
                rec.arrived |= value.get("state") == "arrived"
            else:
                rec.events.append({"topic": key, **value})
    if rec.journey is None:
        raise MetroAtoError(f"{path}: no plan/journey recorded: not a line service")
    return rec


def service_kpis(rec: ServiceRecording) -> dict[str, Any]:
    """The service's KPIs (see the module docstring)."""
    arrivals = {e["leg"]: e for e in rec.events if e.get("event") == "arrival"}
    departures = {e["leg"]: e for e in rec.events if e.get("event") == "departure"}
    stations = []
    for row in rec.journey:
        leg = int(row[0])
        a, d, plan = arrivals.get(leg), departures.get(leg), rec.planned.get(leg)
        entry = {"leg": leg, "journey": int(row[1]), "direction": "down" if row[2] else "up",
                 "timetable_departure_s": float(row[5]), "timetable_arrival_s": float(row[6]),
                 "planned_time_s": float(row[6] - row[5]),
                 "planned_energy_kJ": float(plan[0, 4]) / 1e3 if plan is not None else None,
                 "energy_kJ": rec.energy_j.get(leg, 0.0) / 1e3 if d is not None else None}
        if d is not None:
            entry["departure_deviation_s"] = d["deviation_s"]
            entry["from_stop"] = d.get("stop")
        if a is not None:
            entry.update(arrival_deviation_s=a["deviation_s"], stop_error_m=a["stop_error_m"],
                         to_stop=a.get("stop"))
            if d is not None:
                entry["running_time_s"] = a["time_s"] - d["time_s"]
        stations.append(entry)
    done = [s for s in stations if "arrival_deviation_s" in s]
    arr = np.array([s["arrival_deviation_s"] for s in done]) if done else np.zeros(0)
    dep = np.array([s["departure_deviation_s"] for s in stations
                    if "departure_deviation_s" in s])
    energy = sum(s["energy_kJ"] for s in done)
    planned = sum(s["planned_energy_kJ"] or 0.0 for s in done)
    replans = [s for s in rec.statuses if s.get("state") == "replanned"]
    latency = np.array([s["latency_s"] for s in replans]) if replans else np.zeros(0)
    return {
        "legs": len(stations), "legs_run": len(done), "arrived": rec.arrived,
        "punctuality_pct": 100.0 * float(np.mean(np.abs(arr) <= PUNCTUAL_S)) if done else 0.0,
        "max_arrival_deviation_s": float(np.max(np.abs(arr))) if done else None,
        "max_departure_deviation_s": float(np.max(np.abs(dep))) if dep.size else None,
        "terminus_deviation_s": float(arr[-1]) if done else None,
        "max_stop_error_m": max(abs(s["stop_error_m"]) for s in done) if done else None,
        "energy_kJ": energy, "planned_energy_kJ": planned,
        "energy_vs_plan_pct": 100.0 * (energy / planned - 1.0) if planned else None,
        "replans": len(replans),
        "replan_reasons": sorted({s.get("reason", "") for s in replans}),
        "replans_failed": sum(s.get("state") == "replan-failed" for s in rec.statuses),
        "replan_latency_median_s": float(np.median(latency)) if latency.size else None,
        "replan_latency_max_s": float(np.max(latency)) if latency.size else None,
        "states_recorded": rec.states, "stations": stations}


def service_table(k: dict[str, Any]) -> str:
    """The per-station table and the totals, for the console."""
    lines = [f"  {'leg':>3} {'to':<12} {'dep dev':>8} {'arr dev':>8} {'stop err':>9} "
             f"{'energy':>9} {'plan':>9}"]
    for s in k["stations"]:
        if "arrival_deviation_s" not in s:
            continue
        lines.append(f"  {s['leg']:>3} {str(s.get('to_stop', ''))[:12]:<12} "
                     f"{s['departure_deviation_s']:>+7.2f}s {s['arrival_deviation_s']:>+7.2f}s "
                     f"{s['stop_error_m']:>+8.3f}m {s['energy_kJ']:>7.0f}kJ "
                     f"{s['planned_energy_kJ']:>7.0f}kJ")
    latency = k["replan_latency_max_s"]
    lines.append(f"  punctuality {k['punctuality_pct']:.0f} % within +-{PUNCTUAL_S:g} s, "
                 f"terminus {k['terminus_deviation_s']:+.2f} s, energy {k['energy_kJ']:.0f} kJ "
                 f"({k['energy_vs_plan_pct']:+.2f} % against the plan), {k['replans']} "
                 f"re-plans" + (f" (latency max {latency:.2f} s)" if latency else ""))
    return "\n".join(lines)
