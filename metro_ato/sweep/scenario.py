"""Lines, trains, safety limits and planning problems of sweep points, loaded once per process
and cached by their inputs (a worker runs thousands of points on a few scenarios)."""
from __future__ import annotations

from functools import lru_cache
from typing import Any, Mapping

from metro_ato.errors import ParameterError
from metro_ato.io import load_interval, load_line, load_train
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


@lru_cache(maxsize=32)
def train(spec: str, regenerative_braking: bool) -> Vehicle:
    """The train of a spec (cached by the loader)."""
    return load_train(spec, regenerative_braking=regenerative_braking)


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
    return (train(point["train"], point["regenerative_braking"]),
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
    """The planning problem of a point at `trip_time_s`."""
    vehicle, line = scenario(point)
    return PlanningProblem(vehicle, line, trip_time_s, speed_limit=point["speed_limit"],
                           traction_share=point["traction_share"],
                           braking_share=point["braking_share"],
                           speed_margin_mps=point["speed_margin_mps"])


@lru_cache(maxsize=256)
def _minimum_running_time_s(key: tuple) -> float:
    return planning_problem(dict(zip(PROBLEM_INPUTS, key)), 1.0).track.minimum_running_time_s


def minimum_running_time_s(point: Mapping[str, Any]) -> float:
    """Of the point's planning problem (grid, speed limit and headroom), as `plan` checks it."""
    return _minimum_running_time_s(tuple(point[k] for k in PROBLEM_INPUTS))
