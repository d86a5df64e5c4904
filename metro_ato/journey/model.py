"""A journey: a train's run along a line under a timetable (the paper's future work, Sec. 7).

The timing points follow TTOBench's journey format (metro_ato/data/ttobench/journeys/README.md):
a position with an optional time window [earliest, latest] and optional speed bounds. A stopping
point has both speed bounds 0; a station is one stopping point (arrive and leave within its
window) or two at one position (arrival, then departure; the dwell is their difference). Any
other point is a passing point: a time window and speed bounds inside a run. Times are seconds
from the journey's origin; positions are metres along `Journey.line`, which is the track in
the direction of travel (`Line.reversed()` for a run down the track).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

from metro_ato.errors import ParameterError, require
from metro_ato.model.line import DIRECTIONS, Line

SAME_POSITION_M = 1e-6     # two timing points this close are at one position
STATION_MATCH_M = 0.5      # a stop this close to a track station takes its name


@dataclass(frozen=True)
class TimingPoint:
    """Position [m], time window [s] and speed bounds [m/s]; None = not set (TTOBench null)."""

    position_m: float
    earliest_s: float | None = None
    latest_s: float | None = None
    min_speed_mps: float | None = None
    max_speed_mps: float | None = None

    def check(self, field: str) -> None:
        """Raise ParameterError naming `field` unless the bounds are finite and ordered."""
        require(math.isfinite(self.position_m), f"{field}.position", self.position_m,
                "a finite position")
        for name in ("earliest_s", "latest_s", "min_speed_mps", "max_speed_mps"):
            value = getattr(self, name)
            require(value is None or math.isfinite(value), f"{field}.{name}", value,
                    "a finite number or null")
        for name in ("min_speed_mps", "max_speed_mps"):
            value = getattr(self, name)
            require(value is None or value >= 0.0, f"{field}.{name}", value, "a speed >= 0")
        if self.earliest_s is not None and self.latest_s is not None:
            require(self.earliest_s <= self.latest_s, f"{field}.earliest_s", self.earliest_s,
                    f"an earliest time <= the latest time {self.latest_s:g} s")
        if self.min_speed_mps is not None and self.max_speed_mps is not None:
            require(self.min_speed_mps <= self.max_speed_mps, f"{field}.min_speed_mps",
                    self.min_speed_mps,
                    f"a lower speed bound <= the upper bound {self.max_speed_mps:g} m/s")

    @property
    def is_stopping(self) -> bool:
        return self.min_speed_mps == 0.0 and self.max_speed_mps == 0.0

    @property
    def has_window(self) -> bool:
        return self.earliest_s is not None or self.latest_s is not None


@dataclass(frozen=True)
class Stop:
    """A station of the journey: arrival and departure windows and the least dwell [s]."""

    name: str
    position_m: float
    arrival: TimingPoint
    departure: TimingPoint
    min_dwell_s: float = 0.0


@dataclass(frozen=True)
class Journey:
    """Stops and passing points along `line` (in the direction of travel), in order."""

    name: str
    line: Line
    stops: tuple[Stop, ...]
    passing_points: tuple[TimingPoint, ...] = ()
    direction: str = "up"

    def __post_init__(self) -> None:
        owner = f"Journey {self.name}"
        require(self.direction in DIRECTIONS, "direction", self.direction,
                " or ".join(DIRECTIONS), owner)
        require(len(self.stops) >= 2, "stops", len(self.stops), "at least two stops", owner)
        positions = [s.position_m for s in self.stops]
        require(all(b > a for a, b in zip(positions, positions[1:])), "stops", positions,
                "strictly increasing stop positions", owner)
        require(positions[0] >= 0.0 and positions[-1] <= self.line.length_m + 1e-9, "stops",
                positions, f"positions within the line, [0, {self.line.length_m:g}] m", owner)
        for i, stop in enumerate(self.stops):
            stop.arrival.check(f"stops[{i}].arrival")
            stop.departure.check(f"stops[{i}].departure")
            require(math.isfinite(stop.min_dwell_s) and stop.min_dwell_s >= 0.0,
                    f"stops[{i}].min_dwell_s", stop.min_dwell_s, "a dwell >= 0 s", owner)
        for i, point in enumerate(self.passing_points):
            point.check(f"passing_points[{i}]")
            require(positions[0] < point.position_m < positions[-1],
                    f"passing_points[{i}].position_m", point.position_m,
                    f"a position between the first and the last stop "
                    f"({positions[0]:g}..{positions[-1]:g} m)", owner)
            require(all(abs(point.position_m - p) > SAME_POSITION_M for p in positions),
                    f"passing_points[{i}].position_m", point.position_m,
                    "a position away from every stop", owner)

    @property
    def n_sections(self) -> int:
        return len(self.stops) - 1

    @cached_property
    def section_lines(self) -> tuple[Line, ...]:
        """The line of each section (stop i to stop i + 1), re-based to 0."""
        return tuple(self.line.between(a.position_m, b.position_m, a.name, b.name)
                     for a, b in zip(self.stops, self.stops[1:]))

    def section_of(self, position_m: float) -> int:
        """Index of the section that contains `position_m` (a stop starts its section)."""
        for i, stop in enumerate(self.stops[1:]):
            if position_m < stop.position_m:
                return i
        return self.n_sections - 1

    def passing_in(self, section: int) -> tuple[TimingPoint, ...]:
        """The passing points inside section `section`, in order."""
        a, b = self.stops[section].position_m, self.stops[section + 1].position_m
        return tuple(p for p in self.passing_points if a < p.position_m < b)


def _station_name(line: Line, position_m: float) -> str:
    for station in line.stations:
        if abs(station.position_m - position_m) <= STATION_MATCH_M:
            return station.name
    return f"{position_m:.0f} m"


def journey_from_points(name: str, line: Line, points: Sequence[TimingPoint],
                        direction: str = "up", min_dwell_s: float = 0.0,
                        field: str = "timing points") -> Journey:
    """Group TTOBench timing points into stops and passing points (the README's rules).
    Messages name `field[i]`."""
    require(len(points) >= 2, field, len(points), "at least two timing points")
    for i, point in enumerate(points):
        point.check(f"{field}[{i}]")
        require(0.0 <= point.position_m <= line.length_m + 1e-9, f"{field}[{i}].position",
                point.position_m, f"a position on the line {line.name}, "
                f"[0, {line.length_m:g}] m")
        if i:
            previous = points[i - 1].position_m
            require(point.position_m >= previous - SAME_POSITION_M, f"{field}[{i}].position",
                    point.position_m, f"a position >= {previous:g} m (timing points ordered "
                    "by position)")
    for end, i in (("first", 0), ("last", len(points) - 1)):
        require(points[i].is_stopping, f"{field}[{i}]", _bounds(points[i]),
                f"a stopping point (both speed bounds 0): the {end} timing point")
    stops: list[Stop] = []
    passing: list[TimingPoint] = []
    i = 0
    while i < len(points):
        point = points[i]
        same = [j for j in range(i + 1, len(points))
                if abs(points[j].position_m - point.position_m) <= SAME_POSITION_M]
        if not point.is_stopping:
            if same:
                raise ParameterError(f"{field}[{same[0]}].position", points[same[0]].position_m,
                                     "a position different from the passing point before it "
                                     "(equal positions only for an arrival and a departure)")
            passing.append(point)
            i += 1
            continue
        if len(same) > 1 or (same and not points[same[0]].is_stopping):
            j = same[1] if len(same) > 1 else same[0]
            raise ParameterError(f"{field}[{j}].position", points[j].position_m,
                                 "a new position: only two stopping points (arrival, "
                                 "departure) may share a position")
        departure = points[same[0]] if same else point
        stops.append(Stop(_station_name(line, point.position_m), point.position_m, point,
                          departure, min_dwell_s))
        i += 1 + len(same)
    return Journey(name, line, tuple(stops), tuple(passing), direction)


def _bounds(point: TimingPoint) -> list:
    return [point.min_speed_mps, point.max_speed_mps]
