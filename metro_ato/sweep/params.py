"""What a sweep point is made of: its inputs (with their defaults and the stage that reads
them) and the KPI columns each kind of run writes.

A point is a flat mapping of these inputs, every one resolved (defaults filled in), so each
result row describes its run completely and two points with the same inputs are the same run.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

RUN_KINDS = ("plan", "track", "plan+track")
SCENARIO, PLAN, TRACK = "scenario", "plan", "track"


@dataclass(frozen=True)
class Input:
    """One input of a point: its type, default and the stage that reads it."""

    name: str
    kind: type                      # float, int, str or bool
    default: Any
    stage: str                      # SCENARIO (every run), PLAN (the reference) or TRACK
    help: str
    nullable: bool = False          # None is a value (e.g. budget: the method's default)


INPUTS: dict[str, Input] = {i.name: i for i in (
    Input("line", str, "qingdao", SCENARIO, "bundled line name or file"),
    Input("train", str, "qingdao", SCENARIO, "bundled train name or file"),
    Input("from_stop", int, 0, SCENARIO, "departure stop index (spec field 'section')"),
    Input("to_stop", int, 1, SCENARIO, "arrival stop index (spec field 'section')"),
    Input("direction", str, "up", SCENARIO, "up: the line as stored; down: run the other way"),
    Input("regenerative_braking", bool, True, SCENARIO, "TTOBench trains: regenerative braking"),
    Input("speed_limit", str, "safety", PLAN, "plan under the safety or the fixed line limit"),
    Input("trip_time_s", float, None, PLAN, "planned running time T_D [s]"),
    Input("trip_time_factor", float, None, PLAN,
          "T_D as a multiple of the interval's minimum running time", nullable=True),
    Input("method", str, "rr-abc", PLAN, "planning method"),
    Input("plan_seed", int, 1, PLAN, "seed of the planner's random generator"),
    Input("budget", int, None, PLAN, "planner evaluations (null: the method's default)",
          nullable=True),
    Input("traction_share", float, None, PLAN, "plan headroom: share of the traction envelope"),
    Input("braking_share", float, None, PLAN, "plan headroom: share of the braking envelope"),
    Input("speed_margin_mps", float, None, PLAN, "plan headroom: margin under the limit [m/s]"),
    Input("reference", str, "plan", TRACK, "what a track run follows: plan or coast"),
    Input("controller", str, "atsmc-dob", TRACK, "tracking controller"),
    Input("delay_s", float, 0.5, TRACK, "transport delay T_d of the train [s]"),
    Input("lag_s", float, 0.1, TRACK, "lag time constant tau of the train [s]"),
    Input("dt_s", float, 0.01, TRACK, "control and plant step [s]"),
    Input("mass_error_pct", float, 0.0, TRACK, "true mass minus nominal [%]"),
    Input("rotary_mass_error_pct", float, 0.0, TRACK, "true rotary mass minus nominal [%]"),
    Input("resistance_error_pct", float, 0.0, TRACK, "true resistance minus nominal [%]"),
    Input("noise_std_mps", float, 0.0, TRACK, "speed measurement noise std [m/s]"),
    Input("position_noise_std_m", float, 0.0, TRACK, "position measurement noise std [m]"),
    Input("disturbance_std_mps2", float, 0.0, TRACK, "random gust acceleration std [m/s^2]"),
    Input("seed", int, 0, TRACK, "seed of the plant's noise and gusts"),
)}

# Plan headroom by kind of run, as the `plan` command (the paper's setting) and the `track`
# command (tracking headroom against a delayed train) use them.
PLAN_ONLY_HEADROOM = {"traction_share": 1.0, "braking_share": 1.0, "speed_margin_mps": 0.0}
TRACK_HEADROOM = {"traction_share": 1.0, "braking_share": 0.9, "speed_margin_mps": 0.2}

# KPI columns: name -> type. The planner's carry the prefix "plan_".
PLAN_KPIS: dict[str, type] = {
    "plan_min_running_time_s": float, "plan_energy_kJ": float, "plan_running_time_s": float,
    "plan_time_error_s": float, "plan_avg_jerk_mps3": float, "plan_peak_jerk_mps3": float,
    "plan_fitness_kJ": float, "plan_lower_bound_kJ": float, "plan_gap_pct": float,
    "plan_success": bool, "plan_iterations": int, "plan_evaluations": int,
}
TRACK_KPIS: dict[str, type] = {
    "arrival_time_error_s": float, "running_time_s": float, "energy_kJ": float,
    "reference_energy_kJ": float, "energy_excess_pct": float, "avg_jerk_mps3": float,
    "p95_jerk_mps3": float, "avg_speed_error_mps": float, "max_speed_error_mps": float,
    "stop_error_m": float, "min_safety_margin_mps": float, "stopped": bool,
    "saturated_steps": int, "invalid_input_steps": int, "atp_interventions": int,
}
# Measured, not computed: they differ from run to run and engine to engine.
TIMING_COLUMNS: dict[str, type] = {"worker_cpu_s": float, "loop_cpu_s": float,
                                   "plan_cpu_s": float}
ID_COLUMNS: dict[str, type] = {"point": int, "point_id": str}
ERROR_COLUMN = "error"


def stages(run: str) -> tuple[str, ...]:
    """The stages whose inputs a kind of run reads."""
    return {"plan": (SCENARIO, PLAN), "track": (SCENARIO, PLAN, TRACK),
            "plan+track": (SCENARIO, PLAN, TRACK)}[run]


def input_names(run: str) -> list[str]:
    """The inputs of a point of this kind of run, in column order."""
    keep = stages(run)
    return [name for name, spec in INPUTS.items() if spec.stage in keep]


def kpi_columns(run: str) -> dict[str, type]:
    """KPI columns (name: type) of a run kind."""
    if run == "plan":
        return dict(PLAN_KPIS)
    if run == "track":
        return dict(TRACK_KPIS)
    return {**PLAN_KPIS, **TRACK_KPIS}


def columns(run: str) -> dict[str, type]:
    """Every column of a result row of this kind of run, in order."""
    out: dict[str, type] = dict(ID_COLUMNS)
    out.update({name: INPUTS[name].kind for name in input_names(run)})
    out.update(kpi_columns(run))
    out[ERROR_COLUMN] = str
    out.update(TIMING_COLUMNS if run != "plan" else {"worker_cpu_s": float})
    return out
