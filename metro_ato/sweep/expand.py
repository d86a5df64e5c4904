"""A spec -> its points, each checked against the core before any work starts.

Order: the grid's combinations (the last field varies fastest), each crossed with every case,
each crossed with every random draw. The draws are made once from `random.seed`, so every grid
point and case sees the same draws (common random numbers: controllers compared on the same
trains). `section: all` becomes every stop -> next stop of the point's line. A trip time given
as `trip_time_factor` becomes trip_time_s = factor x the interval's minimum running time.
Every point is then built as the workers will build it (plant parameters, controller, planning
problem, trip time against the minimum running time), so a value the core rejects stops the
sweep here, with the spec field that set it.
"""
from __future__ import annotations

import hashlib
import json
import math
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from metro_ato.control.registry import make_controller
from metro_ato.errors import InfeasibleError, MetroAtoError, ParameterError
from metro_ato.io.catalog import TTOBENCH_PREFIX, bundled_lines, bundled_trains
from metro_ato.planning.api import check_method
from metro_ato.sweep import scenario
from metro_ato.sweep.params import INPUTS, PLAN_ONLY_HEADROOM, TRACK_HEADROOM, input_names
from metro_ato.sweep.spec import ALL_SECTIONS, MAX_POINTS, SECTION, Draw, SpecError, SweepSpec
from metro_ato.sweep.worker import plant_params

# Core field names (in their ParameterError) -> the spec field that sets them.
_CORE_FIELDS = {"speed_noise_std_mps": "noise_std_mps", "from_stop/to_stop": SECTION,
                "delay": "delay_s", "lag": "lag_s", "dt": "dt_s"}
REFERENCE_INPUTS = ("line", "train", "from_stop", "to_stop", "direction", "regenerative_braking",
                    "trip_time_s")
PLAN_INPUTS = ("speed_limit", "method", "plan_seed", "budget", "traction_share",
               "braking_share", "speed_margin_mps")


@dataclass(frozen=True)
class Point:
    """One run of a study: its inputs and their digest."""
    index: int          # position in the expansion order
    point_id: str       # digest of the run kind and the inputs
    inputs: dict[str, Any]


def expand(spec: SweepSpec) -> list[Point]:
    """Every point of `spec`, checked; raises SpecError naming the field of a bad value."""
    draws = draw_values(spec)
    grid = dict(spec.grid)
    if spec.fixed.get(SECTION) == ALL_SECTIONS:  # every section: the outermost grid field
        grid = {SECTION: [ALL_SECTIONS], **grid}
    cases = spec.cases or [{}]
    per_combination = len(cases) * spec.random_count
    _check_count(spec, math.prod(len(v) for v in grid.values()) * per_combination)
    combos = list(_combinations(spec, grid))  # (the count above took 'all' as one section)
    _check_count(spec, len(combos) * per_combination)
    points: list[Point] = []
    seen: dict[str, int] = {}
    controllers: set[tuple] = set()
    for raw, origin in _raw_points(spec, combos, cases, draws):
        inputs = _resolved(spec, raw, origin)
        _check(spec, inputs, origin, controllers)
        pid = point_id(spec.run, inputs)
        if pid in seen:
            raise SpecError(spec.path, origin.get(SECTION, "grid"), f"point {len(points)} "
                            f"repeats point {seen[pid]} (the same inputs): list each "
                            "combination once")
        seen[pid] = len(points)
        points.append(Point(len(points), pid, inputs))
    return points


def _check_count(spec: SweepSpec, total: int) -> None:
    if total > MAX_POINTS:
        raise SpecError(spec.path, "grid", f"{total} points (grid x cases x random.count): "
                        f"expected at most {MAX_POINTS}")


def point_id(run: str, inputs: dict[str, Any]) -> str:
    """A digest of the run kind and its inputs: the same inputs give the same id."""
    text = json.dumps({"run": run, **inputs}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def reference_inputs(inputs: dict[str, Any]) -> dict[str, Any]:
    """What the reference a track point follows depends on (shared by many points)."""
    keys = REFERENCE_INPUTS + (PLAN_INPUTS if inputs["reference"] == "plan" else ())
    return {"reference": inputs["reference"], **{k: inputs[k] for k in keys}}


def reference_id(inputs: dict[str, Any]) -> str:
    """The id of the planned reference a tracking point uses."""
    return point_id("reference", reference_inputs(inputs))


def draw_values(spec: SweepSpec) -> dict[str, list[Any]]:
    """`random.count` values of every drawn field, from one generator seeded `random.seed`,
    fields in the order of the spec."""
    rng = np.random.default_rng(spec.random_seed)
    return {name: _draw(rng, d, spec.random_count) for name, d in spec.draws.items()}


def _draw(rng: np.random.Generator, d: Draw, n: int) -> list[Any]:
    if d.distribution == "choice":
        return [d.args[k] for k in rng.integers(0, len(d.args), n)]
    if d.distribution == "integers":
        return [int(v) for v in rng.integers(d.args[0], d.args[1], n)]
    lo, hi = d.args
    values = rng.uniform(lo, hi, n) if d.distribution == "uniform" else rng.normal(lo, hi, n)
    if d.clip is not None:
        values = np.clip(values, *d.clip)
    return [float(v) for v in values]


def _combinations(spec: SweepSpec, grid: dict[str, list]) -> Iterator[dict[str, Any]]:
    """The grid's combinations, the last field fastest; 'all' sections of the line that the
    combination (or fixed) has."""
    names = list(grid)

    def walk(k: int, combo: dict[str, Any]) -> Iterator[dict[str, Any]]:
        if k == len(names):
            yield dict(combo)
            return
        name = names[k]
        for value in grid[name]:
            if name == SECTION and value == ALL_SECTIONS:
                for section in _all_sections(spec, combo):
                    yield from walk(k + 1, {**combo, name: section})
            else:
                yield from walk(k + 1, {**combo, name: value})
    yield from walk(0, {})


def _all_sections(spec: SweepSpec, combo: dict[str, Any]) -> list[tuple[int, int]]:
    where = f"grid.{SECTION}" if SECTION in spec.grid else f"fixed.{SECTION}"
    if any(SECTION in case or "line" in case for case in spec.cases) or "line" in spec.draws:
        raise SpecError(spec.path, where, "'all' takes the sections of the line in fixed or "
                        "in the grid before section; here the line comes from cases or random")
    line = _data_file(combo.get("line", spec.fixed.get("line", INPUTS["line"].default)),
                      bundled_lines(), spec.folder)
    direction = combo.get("direction", spec.fixed.get("direction", "up"))
    origin = {"line": f"grid.line" if "line" in combo else "fixed.line",
              "direction": "grid.direction" if "direction" in combo else "fixed.direction"}
    with _named(spec.path, origin, "line"):
        stops = scenario.stop_count(line, direction)
    return [(k, k + 1) for k in range(stops - 1)]


def _raw_points(spec, combos, cases, draws) -> Iterator[tuple[dict, dict]]:
    for combo in combos:
        for k, case in enumerate(cases):
            for i in range(spec.random_count):
                raw = dict(spec.fixed)
                origin = {name: f"fixed.{name}" for name in spec.fixed}
                raw.update(combo)
                origin.update({name: f"grid.{name}" for name in combo})
                raw.update(case)
                origin.update({name: f"cases[{k}].{name}" for name in case})
                for name, values in draws.items():
                    raw[name] = values[i]
                    origin[name] = f"random.draws.{name} (draw {i})"
                yield raw, origin


def _resolved(spec: SweepSpec, raw: dict, origin: dict) -> dict[str, Any]:
    """The point's inputs with defaults filled in."""
    names = input_names(spec.run)
    headroom = PLAN_ONLY_HEADROOM if spec.run == "plan" else TRACK_HEADROOM
    inputs = {}
    for name in names:
        if name in raw:
            inputs[name] = raw[name]
        elif name in headroom:
            inputs[name] = headroom[name]
        elif name not in ("from_stop", "to_stop"):
            inputs[name] = INPUTS[name].default
    inputs["line"] = _data_file(inputs["line"], bundled_lines(), spec.folder)
    inputs["train"] = _data_file(inputs["train"], bundled_trains(), spec.folder)
    if spec.run == "plan+track" and inputs.get("reference") != "plan":
        raise SpecError(spec.path, origin.get("reference", "reference"), "a plan+track study "
                        "tracks its plan: reference must be 'plan' (use run: track for 'coast')")
    first, last = raw.get(SECTION, (0, 1))
    with _named(spec.path, origin, "line"):
        stops = scenario.stop_count(inputs["line"], inputs["direction"])
    if last >= stops:
        raise SpecError(spec.path, origin.get(SECTION, "section (default [0, 1])"),
                        f"[{first}, {last}] is not allowed: {inputs['line']} has stops 0 to "
                        f"{stops - 1}")
    return dict(inputs, from_stop=first, to_stop=last)


def _data_file(value: str, bundled: dict, folder: Path) -> str:
    """A bundled name as it is; a relative file path read from the spec's folder."""
    if value in bundled or TTOBENCH_PREFIX + value in bundled or Path(value).is_absolute():
        return value
    candidate = folder / value
    return str(candidate.resolve()) if candidate.is_file() else value


def _check(spec: SweepSpec, inputs: dict[str, Any], origin: dict, controllers: set) -> None:
    """Build what the worker builds for this point, so the core's checks run now; resolve
    trip_time_factor. Raises SpecError naming the spec field."""
    path = spec.path
    with _named(path, origin, "train"):
        scenario.train(inputs["train"], inputs["regenerative_braking"])
    with _named(path, origin, SECTION):
        scenario.scenario(inputs)
    with _named(path, origin):
        for name in ("seed", "plan_seed"):  # numpy's generators take seeds >= 0
            if inputs.get(name, 0) < 0:
                raise ParameterError(name, inputs[name], "a seed >= 0")
        if inputs.get("reference", "plan") == "plan":
            check_method(inputs["method"])
            _check_budget(inputs["budget"])
        scenario.planning_problem(inputs, inputs["trip_time_s"] or 1.0)  # checks its fields
        if spec.run != "plan":
            plant_params(inputs)
            key = (inputs["controller"], inputs["delay_s"], inputs["lag_s"], inputs["dt_s"])
            if key not in controllers:
                make_controller(*key)
                controllers.add(key)
    factor = inputs.get("trip_time_factor")
    with _named(path, origin, "trip_time_factor" if factor is not None else "trip_time_s"):
        minimum = scenario.minimum_running_time_s(inputs)
        if factor is not None:
            if not (math.isfinite(factor) and factor >= 1.0):
                raise ParameterError("trip_time_factor", factor, "a factor >= 1 of the "
                                     "minimum running time")
            inputs["trip_time_s"] = round(factor * minimum, 3)
        _check_trip_time(inputs, minimum)


@contextmanager
def _named(path: str, origin: dict, field: str | None = None) -> Iterator[None]:
    """Turn an error of the core into a SpecError naming the spec field that set the value:
    `field`, or the field named by the core's ParameterError."""
    try:
        yield
    except (MetroAtoError, ValueError) as exc:
        core = getattr(exc, "field", None) if isinstance(exc, ParameterError) else None
        name = _CORE_FIELDS.get(str(core), str(core)) if core is not None else field
        where = origin.get(name) or (f"{name} (default)" if name else "fixed")
        raise SpecError(path, where, str(exc)) from None


def _check_trip_time(inputs: dict[str, Any], minimum_s: float) -> None:
    """PlanningProblem.check_trip_time with the minimum running time cached per interval."""
    if inputs["trip_time_s"] < minimum_s:
        vehicle, line = scenario.scenario(inputs)
        raise InfeasibleError(
            f"trip time {inputs['trip_time_s']:g} s is below the minimum running time "
            f"{minimum_s:.2f} s of {vehicle.name} on {line.name} under the "
            f"{inputs['speed_limit']} speed limit: choose a trip time >= {minimum_s:.2f} s")


def _check_budget(budget: Any) -> None:
    if budget is not None and budget < 1:
        raise ParameterError("budget", budget, "a positive number of evaluations (or null: the "
                             "method's default)")


