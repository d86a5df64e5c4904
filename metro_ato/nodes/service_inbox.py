"""A line service's latched inputs: the timetable (`plan/journey`) and the section profiles
(`plan/sections`), parsed into core objects for the plant and the controller nodes.

`plan/sections` carries the rows of one or more legs of one plan revision; the inbox keeps,
per leg, the section of the highest revision seen. Malformed or foreign messages are counted
and ignored (`guard.InputGuard`), as the other inboxes do.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from rclpy.node import Node

from metro_ato.errors import MessageError, MetroAtoError
from metro_ato.model.line import DIRECTIONS, Line
from metro_ato.nodes.guard import InputGuard
from metro_ato.nodes.identity import ForeignMessage
from metro_ato.nodes.messages import table_from_msg, table_msg
from metro_ato.nodes.qos import subscription
from metro_ato.profile import PROFILE_FIELDS, SpeedProfile
from metro_ato.service.planner import Section
from metro_ato.service.schedule import ServiceLeg, ServiceSchedule



def journey_rows(schedule: ServiceSchedule) -> np.ndarray:
    """The `plan/journey` rows of a schedule."""
    return np.array([[leg.index, leg.journey, DIRECTIONS.index(leg.direction), leg.start_m,
                      leg.end_m, leg.departure_s, leg.arrival_s, leg.min_dwell_s]
                     for leg in schedule.legs], dtype=float)


def section_rows(sections: list[Section], directions: dict[int, str]) -> np.ndarray:
    """The `plan/sections` rows of `sections` (one revision)."""
    parts = []
    for s in sections:
        p = s.profile
        n = len(p.t_s)
        head = np.tile([s.revision, s.leg, DIRECTIONS.index(directions[s.leg]), s.departure_s,
                        s.energy_j], (n, 1))
        parts.append(np.column_stack([head, p.t_s, p.s_m, p.v_mps, p.a_mps2, p.mode]))
    return np.vstack(parts)


def sections_msg(sections: list[Section], directions: dict[int, str], run_id: str):
    """The `plan/sections` table of `sections` (revisioned leg profiles) of run `run_id`."""
    return table_msg("plan/sections", section_rows(sections, directions), run_id)


def _station_name(line: Line, position_m: float) -> str:
    station = min(line.stations, key=lambda st: abs(st.position_m - position_m))
    return station.name if abs(station.position_m - position_m) <= 1.0 else f"{position_m:.0f} m"


def schedule_from_rows(rows: np.ndarray, lines: dict[str, Line]) -> ServiceSchedule:
    """The ServiceSchedule of `plan/journey` rows (station names from `lines`)."""
    legs = []
    for i, row in enumerate(rows):
        index, journey, direction = int(row[0]), int(row[1]), int(row[2])
        if index != i or direction not in (0, 1):
            raise MessageError(f"plan/journey: row {i}: leg {index}, direction {direction} is "
                               f"not allowed: expected leg {i} and direction 0 or 1")
        d = DIRECTIONS[direction]
        legs.append(ServiceLeg(index, journey, 0, d, _station_name(lines[d], row[3]),
                               _station_name(lines[d], row[4]), float(row[3]), float(row[4]),
                               float(row[5]), float(row[6]), float(row[7])))
    journeys = sorted({leg.journey for leg in legs})
    directions = tuple(next(leg.direction for leg in legs if leg.journey == j) for j in journeys)
    return ServiceSchedule(tuple(legs), tuple(0.0 for _ in journeys), directions)


class SectionInbox:
    """Keeps the latest section of every leg from `plan/sections` and the `plan/journey`
    rows; calls `on_sections(legs)` with the legs a message changed."""

    def __init__(self, node: Node, on_sections: Callable[[list[int]], None],
                 guard: InputGuard, run_id: str, on_journey: Callable[[np.ndarray], None]
                 | None = None) -> None:
        self._node, self._guard, self._run_id = node, guard, run_id
        self._on_sections, self._on_journey = on_sections, on_journey
        self.sections: dict[int, Section] = {}
        self.directions: dict[int, str] = {}
        self.journey: np.ndarray | None = None
        self.rejected = 0
        self._subs = [subscription(node, "plan/sections", self._on_sections_msg)]
        if on_journey is not None:
            self._subs.append(subscription(node, "plan/journey", self._on_journey_msg))

    def _decode(self, topic_name: str, msg):
        try:
            return table_from_msg(topic_name, msg, run_id=self._run_id)
        except ForeignMessage as exc:
            self._guard.note_foreign(exc)
        except MetroAtoError as exc:
            self.rejected += 1
            self._node.get_logger().error(f"ignored {topic_name}: {exc}")
        return None

    def _on_journey_msg(self, msg) -> None:
        rows = self._decode("plan/journey", msg)
        if rows is not None:
            self.journey = rows
            self._on_journey(rows)

    def _on_sections_msg(self, msg) -> None:
        rows = self._decode("plan/sections", msg)
        if rows is None:
            return
        changed = []
        try:
            for leg in np.unique(rows[:, 1]).astype(int):
                part = rows[rows[:, 1] == leg]
                revision = int(part[0, 0])
                old = self.sections.get(leg)
                if old is not None and old.revision >= revision:
                    continue
                profile = SpeedProfile.from_arrays(dict(zip(PROFILE_FIELDS, part[:, 5:].T)))
                self.sections[leg] = Section(int(leg), revision, float(part[0, 3]), profile,
                                             float(part[0, 4]))
                self.directions[leg] = DIRECTIONS[int(part[0, 2])]
                changed.append(int(leg))
        except (MetroAtoError, IndexError) as exc:
            self.rejected += 1
            self._node.get_logger().error(f"ignored plan/sections: {exc}")
            return
        if changed:
            self._on_sections(changed)
