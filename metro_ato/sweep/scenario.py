"""Lines, trains, safety limits and planning problems of sweep points, loaded once per process
and cached by their inputs (a worker runs thousands of points on a few scenarios)."""
from __future__ import annotations

from functools import lru_cache
from typing import Any, Mapping

from metro_ato.errors import ParameterError
from metro_ato.io import load_interval, load_line, load_train
from metro_ato.model.energy import with_supply
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.planning.problem import PlanningProblem
from metro_ato.safety.limits import SafetyLimits, compute_safety_limits


def oriented(line: Line, direction: str) -> Line:
    """The whole line as run in `direction`: "up" as stored, "down" the other way
    (`Line.reversed`: positions mirrored, gradients negated, stations reversed)."""
    if direction == "up":
        return line
    if direction == "down":
        return line.reversed()
    raise ParameterError("direction", direction, "'up' or 'down'")


def section_label(direction: str, section: int, stops: int) -> str:
    """Section `section` (counted along the direction of travel) of a line of `stops` stops,
    named by the line file's stop indices: "4->5" up, "down 5->4" for 4->5 run the other way."""
    if direction == "up":
        return f"{section}->{section + 1}"
    return f"down {stops - 1 - section}->{stops - 2 - section}"


@lru_cache(maxsize=32)
def train(spec: str, regenerative_braking: bool, receptivity: float | None = None,
          auxiliary_power_kw: float | None = None) -> Vehicle:
    """The train of a spec with the point's supply (None: the train file's receptivity or
    auxiliary power)."""
    vehicle = load_train(spec, regenerative_braking=regenerative_braking)
    return with_supply(vehicle, receptivity, auxiliary_power_kw)


@lru_cache(maxsize=16)
def stop_count(line_spec: str, direction: str) -> int:
    """How many stops the line has in `direction`."""
    return len(oriented(load_line(line_spec), direction).stations)


@lru_cache(maxsize=64)
def interval(line_spec: str, from_stop: int, to_stop: int, direction: str) -> Line:
    """Stop `from_stop` to stop `to_stop`, counted along the direction of travel."""
    if direction == "up":  # as the `line`/`plan`/`track` commands load it
        return load_interval(line_spec, from_stop, to_stop)
    return oriented(load_line(line_spec), direction).interval(from_stop, to_stop)


def scenario(point: Mapping[str, Any]) -> tuple[Vehicle, Line]:
    """The train and interval of a point."""
    return (train(point["train"], point["regenerative_braking"], point.get("receptivity"),
                  point.get("auxiliary_power_kw")),
            interval(point["line"], point["from_stop"], point["to_stop"], point["direction"]))


@lru_cache(maxsize=64)
def _limits(train_spec: str, regen: bool, line_spec: str, from_stop: int, to_stop: int,
            direction: str) -> SafetyLimits:
    return compute_safety_limits(train(train_spec, regen),
                                 interval(line_spec, from_stop, to_stop, direction))


def safety_limits(point: Mapping[str, Any]) -> SafetyLimits:
    """The safety limits of a point's train and interval."""
    return _limits(point["train"], point["regenerative_braking"], point["line"],
                   point["from_stop"], point["to_stop"], point["direction"])


PROBLEM_INPUTS = ("train", "regenerative_braking", "line", "from_stop", "to_stop", "direction",
                  "speed_limit", "traction_share", "braking_share", "speed_margin_mps")


def planning_problem(point: Mapping[str, Any], trip_time_s: float) -> PlanningProblem:
    """The planning problem of a point at `trip_time_s` (the objective: traction unless the
    point sets it)."""
    vehicle, line = scenario(point)
    return PlanningProblem(vehicle, line, trip_time_s, speed_limit=point["speed_limit"],
                           traction_share=point["traction_share"],
                           braking_share=point["braking_share"],
                           speed_margin_mps=point["speed_margin_mps"],
                           objective=point.get("objective", "traction"))


@lru_cache(maxsize=256)
def _minimum_running_time_s(key: tuple) -> float:
    return planning_problem(dict(zip(PROBLEM_INPUTS, key)), 1.0).track.minimum_running_time_s


def minimum_running_time_s(point: Mapping[str, Any]) -> float:
    """Of the point's planning problem (grid, speed limit and headroom), as `plan` checks it."""
    return _minimum_running_time_s(tuple(point[k] for k in PROBLEM_INPUTS))
