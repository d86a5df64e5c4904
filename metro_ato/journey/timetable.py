"""A plain timetable without a journey file: stops I..J of a track, dwell times and a total.

The total journey time is either given in seconds or as a running-time supplement: T_J =
(1 + p) sum_i T_min,i + sum dwell, with T_min,i the fastest running time of section i on the
planning grid. The first departure is at 0 and the terminus arrival at T_J exactly; the
intermediate stops carry no window (the allocation chooses their times).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

from metro_ato.errors import InfeasibleError, ParameterError, require
from metro_ato.journey.model import DIRECTIONS, Journey, Stop, TimingPoint
from metro_ato.model.line import Line
from metro_ato.planning import PlanningProblem


def section_problem(template: PlanningProblem, line: Line, trip_time_s: float = 1.0,
                    **changes) -> PlanningProblem:
    """`template`'s train and settings on `line` for `trip_time_s`."""
    return replace(template, line=line, trip_time_s=trip_time_s, **changes)


def min_running_time_s(template: PlanningProblem, line: Line) -> float:
    """The fastest running time of `line` on the planning grid (flat-out under the limit)."""
    return section_problem(template, line).track.minimum_running_time_s


def stop_indices(track: Line, from_stop: int | None, to_stop: int | None,
                 direction: str = "up") -> list[int]:
    """Track stop indices from `from_stop` to `to_stop` in the direction of travel (defaults:
    the whole track); down runs from a higher index to a lower one."""
    require(direction in DIRECTIONS, "direction", direction, " or ".join(DIRECTIONS))
    n = len(track.stations)
    first = from_stop if from_stop is not None else (0 if direction == "up" else n - 1)
    last = to_stop if to_stop is not None else (n - 1 if direction == "up" else 0)
    for name, value in (("--from-stop", first), ("--to-stop", last)):
        if not 0 <= value < n:
            raise ParameterError(name, value, f"a stop index of {track.name} in [0, {n - 1}]")
    if first == last:
        raise ParameterError("--to-stop", last, f"a stop other than --from-stop {first}")
    if (last > first) != (direction == "up"):
        other = "down" if direction == "up" else "up"
        raise ParameterError("--direction", direction, f"{other}: stop {first} -> {last} runs "
                             f"{other} the track")
    step = 1 if last > first else -1
    return list(range(first, last + step, step))


def dwell_list(dwell_s: float | Sequence[float], n_intermediate: int) -> list[float]:
    """One dwell per intermediate stop from a single value or a per-stop list."""
    if isinstance(dwell_s, (int, float)):
        values = [float(dwell_s)] * n_intermediate
    else:
        values = [float(d) for d in dwell_s]
        if len(values) != n_intermediate:
            raise ParameterError("--dwell", list(dwell_s), f"one dwell or {n_intermediate} "
                                 "(one per intermediate stop)")
    for value in values:
        if not (math.isfinite(value) and 0.0 <= value <= 3600.0):
            raise ParameterError("--dwell", value, "a dwell in [0, 3600] s")
    return values


def plain_journey(track: Line, template: PlanningProblem, from_stop: int | None = None,
                  to_stop: int | None = None, direction: str = "up",
                  dwell_s: float | Sequence[float] = 30.0, supplement: float | None = None,
                  journey_time_s: float | None = None) -> Journey:
    """The journey over stops `from_stop`..`to_stop` of `track` with a total time given as
    `supplement` (a fraction, 0.08 = 8 %) or `journey_time_s` (see the module doc)."""
    if (supplement is None) == (journey_time_s is None):
        raise ParameterError("--supplement/--journey-time", (supplement, journey_time_s),
                             "exactly one of the two")
    indices = stop_indices(track, from_stop, to_stop, direction)
    line = track.reversed() if direction == "down" else track
    n = len(track.stations)
    stations = [line.stations[n - 1 - i if direction == "down" else i] for i in indices]
    dwells = dwell_list(dwell_s, len(stations) - 2)
    minimum = sum(min_running_time_s(template, line.between(a.position_m, b.position_m,
                                                            a.name, b.name))
                  for a, b in zip(stations, stations[1:]))
    if supplement is not None:
        if not (math.isfinite(supplement) and 0.0 <= supplement <= 2.0):
            raise ParameterError("--supplement", f"{100 * supplement:g} %",
                                 "a supplement in [0, 200] %")
        total = (1.0 + supplement) * minimum + sum(dwells)
    else:
        total = float(journey_time_s or 0.0)
        least = minimum + sum(dwells)
        if not (math.isfinite(total) and total >= least):
            raise InfeasibleError(
                f"--journey-time {journey_time_s:g} s is {least - total:.2f} s shorter than the "
                f"fastest run over stops {indices[0]}..{indices[-1]} ({minimum:.2f} s running "
                f"+ {sum(dwells):g} s dwell = {least:.2f} s)")
    dwell_of = [0.0] + dwells + [0.0]
    free = TimingPoint(0.0)
    stops = []
    for k, station in enumerate(stations):
        if k == 0:
            point = TimingPoint(station.position_m, 0.0, 0.0, 0.0, 0.0)
            stops.append(Stop(station.name, station.position_m, point, point))
        elif k == len(stations) - 1:
            point = TimingPoint(station.position_m, total, total, 0.0, 0.0)
            stops.append(Stop(station.name, station.position_m, point, point))
        else:
            point = replace(free, position_m=station.position_m, min_speed_mps=0.0,
                            max_speed_mps=0.0)
            stops.append(Stop(station.name, station.position_m, point, point, dwell_of[k]))
    name = f"{track.name}_{direction}_{indices[0]}_{indices[-1]}"
    return Journey(name, line, tuple(stops), (), direction)
