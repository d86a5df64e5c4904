"""What a worker runs: a plan point, a shared reference, a track point. Each returns a plain
dict (a result row or a reference payload); an error inside a point becomes the row's
`error`, never an exception out of the worker.

A track point assembles its run as `python -m metro_ato track` does (the same plant, controller
and planner defaults), from objects cached per process: the line, the train, the safety
limits, the reference profile and its ReferenceTable (an immutable look-up table), so the
worker's time goes to the closed loop. Times are the worker thread's CPU time.
"""
from __future__ import annotations

import json
import os
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from metro_ato.control.base import ReferenceTable
from metro_ato.control.closed_loop import run_closed_loop
from metro_ato.control.reference import coast_reference
from metro_ato.control.registry import make_controller
from metro_ato.plant.train_plant import PlantParams, TrainPlant
from metro_ato.planning.api import PlanResult, plan
from metro_ato.planning.headroom import plan_for_tracking
from metro_ato.planning.optimal import certified_gap
from metro_ato.planning.problem import PlanningProblem
from metro_ato.profile import PROFILE_FIELDS, SpeedProfile
from metro_ato.sweep import scenario
from metro_ato.sweep.params import ERROR_COLUMN, TRACK_KPIS

MAX_ERROR_CHARS = 500
CACHED_REFERENCES = 32


def plant_params(inputs: Mapping[str, Any]) -> PlantParams:
    """The plant of a track point (the `track` command's mapping of its options)."""
    return PlantParams(delay_s=inputs["delay_s"], lag_s=inputs["lag_s"], dt_s=inputs["dt_s"],
                       mass_error_pct=inputs["mass_error_pct"],
                       rotary_mass_error_pct=inputs["rotary_mass_error_pct"],
                       resistance_error_pct=inputs["resistance_error_pct"],
                       speed_noise_std_mps=inputs["noise_std_mps"],
                       position_noise_std_m=inputs["position_noise_std_m"],
                       disturbance_std_mps2=inputs["disturbance_std_mps2"])


def error_text(exc: BaseException) -> str:
    """An exception as one bounded line for the error column."""
    text = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS - 3] + "..."


def _plan(inputs: Mapping[str, Any], tracked: bool = False
          ) -> tuple[PlanResult, PlanningProblem]:
    """The point's plan and the problem it solved; a plan to be `tracked` is planned as
    `track --trip-time` plans (planning.headroom.plan_for_tracking: the train's
    cell-consistent traction share and the comfort headroom)."""
    problem = scenario.planning_problem(inputs, inputs["trip_time_s"])
    if tracked:
        tracking = plan_for_tracking(problem, inputs["method"], inputs["plan_seed"],
                                     inputs["budget"])
        return tracking.result, tracking.problem
    result = plan(problem, inputs["method"], rng=np.random.default_rng(inputs["plan_seed"]),
                  budget=inputs["budget"])
    return result, problem


def plan_kpis(result: PlanResult, problem: PlanningProblem) -> dict[str, Any]:
    """The planning KPIs of a point's result; the bound and its gap are of the problem's
    objective (the gap of "net" relative to the energy drawn, `certified_gap`)."""
    bound, electrical = result.lower_bound_j, result.electrical
    value = electrical.net_j if problem.track.net else result.energy_j
    minimum_s = problem.track.minimum_running_time_s
    return {
        "plan_min_running_time_s": minimum_s, "plan_energy_kJ": result.energy_j / 1e3,
        "plan_running_time_s": result.running_time_s, "plan_time_error_s": result.time_error_s,
        "plan_avg_jerk_mps3": result.avg_jerk_mps3,
        "plan_peak_jerk_mps3": result.peak_jerk_mps3, "plan_fitness_kJ": result.fun / 1e3,
        "plan_lower_bound_kJ": None if bound is None else bound / 1e3,
        "plan_gap_pct": (None if bound is None
                         else 100.0 * certified_gap(problem, value, bound, electrical)),
        "plan_success": bool(result.success), "plan_iterations": int(result.nit),
        "plan_evaluations": int(result.nfev),
        **{f"plan_{name}": kj for name, kj in electrical.kpis().items()},
    }


def run_plan_point(point: dict[str, Any]) -> dict[str, Any]:
    """A row of a plan study: the planner's KPIs for the point."""
    start = time.thread_time()
    row = dict(point)
    try:
        row.update(plan_kpis(*_plan(point)))
    except Exception as exc:  # noqa: BLE001 (any failure of a point is that point's row)
        row[ERROR_COLUMN] = error_text(exc)
    row["worker_cpu_s"] = time.thread_time() - start
    return row


def compute_reference(inputs: dict[str, Any], reference_id: str) -> dict[str, Any]:
    """The profile track points follow (planned or coast), with the plan's KPIs."""
    start = time.thread_time()
    try:
        if inputs["reference"] == "plan":
            result, problem = _plan(inputs, tracked=True)
            profile, kpis = result.profile, plan_kpis(result, problem)
        else:
            vehicle, line = scenario.scenario(inputs)
            profile = coast_reference(vehicle, line, inputs["trip_time_s"],
                                      limit=scenario.safety_limits(inputs).safety)
            kpis = {}
    except Exception as exc:  # noqa: BLE001
        return {"id": reference_id, ERROR_COLUMN: error_text(exc)}
    return {"id": reference_id, "arrays": {k: getattr(profile, k) for k in PROFILE_FIELDS},
            "meta": dict(profile.meta), "kpis": kpis, "cpu_s": time.thread_time() - start}


def save_reference(payload: dict[str, Any], path: Path) -> None:
    """Write a reference payload atomically (a kill never leaves half a file)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **payload["arrays"], _meta=json.dumps(
            {"id": payload["id"], "meta": payload["meta"], "kpis": payload["kpis"],
             "cpu_s": payload["cpu_s"]}))
    os.replace(tmp, path)


def load_reference(path: str | Path) -> dict[str, Any]:
    """A planned reference saved by a plan point (header and profile arrays)."""
    with np.load(path) as data:
        head = json.loads(str(data["_meta"]))
        arrays = {k: data[k] for k in PROFILE_FIELDS}
    return dict(head, arrays=arrays)


_references: OrderedDict[tuple, tuple[SpeedProfile, ReferenceTable, dict, float]] = \
    OrderedDict()


def _reference(handle: str | dict[str, Any], dt_s: float):
    """(profile, table, plan KPIs, plan CPU s) of a reference given as a file (local pool)
    or as its payload (Dask), cached per process."""
    key = (handle if isinstance(handle, str) else handle["id"], dt_s)
    hit = _references.get(key)
    if hit is not None:
        _references.move_to_end(key)
        return hit
    payload = load_reference(handle) if isinstance(handle, str) else handle
    profile = SpeedProfile.from_arrays(payload["arrays"], **payload["meta"])
    entry = (profile, ReferenceTable.from_profile(profile, dt_s), payload["kpis"],
             payload["cpu_s"])
    _references[key] = entry
    if len(_references) > CACHED_REFERENCES:
        _references.popitem(last=False)
    return entry


def run_track_point(point: dict[str, Any], handle: str | dict[str, Any],
                    with_plan_kpis: bool) -> dict[str, Any]:
    """A row of a track study: the closed loop's KPIs (and the plan's, for plan+track)."""
    start = time.thread_time()
    row = dict(point)
    try:
        profile, table, kpis, plan_cpu_s = _reference(handle, point["dt_s"])
        if with_plan_kpis:
            row.update(kpis)
            row["plan_cpu_s"] = plan_cpu_s
        vehicle, line = scenario.scenario(point)
        limits = scenario.safety_limits(point)
        plant = TrainPlant(vehicle, line, plant_params(point),
                           np.random.default_rng(point["seed"]), limits=limits)
        controller = make_controller(point["controller"], point["delay_s"], point["lag_s"],
                                     point["dt_s"], envelope=plant.nominal_tables)
        loop_start = time.thread_time()
        result = run_closed_loop(profile, controller, plant, limit=limits.safety,
                                 reference=table)
        row["loop_cpu_s"] = time.thread_time() - loop_start
        summary = result.summary()
        row.update({name: kind(summary[name]) for name, kind in TRACK_KPIS.items()})
    except Exception as exc:  # noqa: BLE001
        row[ERROR_COLUMN] = error_text(exc)
    row["worker_cpu_s"] = time.thread_time() - start
    return row


def failed_row(point: dict[str, Any], message: str) -> dict[str, Any]:
    """The row of a point that did not run (its reference failed, its worker died)."""
    return dict(point, **{ERROR_COLUMN: message[:MAX_ERROR_CHARS]})


def worker_pid(hold_s: float = 0.0) -> int:
    """The process a task runs in, after holding it `hold_s` (the engines' warm-up task:
    importing this module imports the core)."""
    time.sleep(hold_s)
    return os.getpid()
