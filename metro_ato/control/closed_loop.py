"""Reference + controller + plant -> time series and the KPIs of Table 9.

Step k: the controller reads the measured state at t_k and the reference, the plant applies
the command over [t_k, t_k+1). Samples follow `metro_ato.metrics`: s, v at t_k; a, forces and
command on [t_k, t_k+1). The trip ends when, past the reference's end, the train has stood
still for `dwell_s`; the arrival time is the start of that final standstill (which may come
before the reference's end: an early arrival) and the series is cut there. A train that never settles ends at `max_overrun_s` past the reference.
The controller starts `lead_s` (default `departure_lead_s`: T_d + 5 tau) before the timetabled
departure at t = 0 while the train stands on its holding brake, released at t = 0
(`TrainPlant.reset(hold_s=lead)`): the ATO knows its schedule and its actuator, so the traction
effort is built up through the delay and the lag before the departure (the usual start
against the brake) instead of the train lagging tau behind a reference that departs at full
traction. Nothing moves before t = 0.
"""
from __future__ import annotations

import math
from array import array
from dataclasses import dataclass, field
from itertools import chain
from typing import Any

from mypy_extensions import mypyc_attr
import numpy as np

from metro_ato.control.base import (
    STATUS_INVALID_INPUT,
    STATUS_OK,
    STATUS_SATURATED,
    Controller,
    ReferenceTable,
)
from metro_ato.errors import require
from metro_ato.metrics import RunKpis
from metro_ato.plant.train_plant import PlantParams, TrainPlant, TrainState
from metro_ato.profile import SpeedProfile
from metro_ato.safety.limits import SpeedCurve


@mypyc_attr(native_class=False)  # a plain Python class: pickles, copies
@dataclass(frozen=True, eq=False)
class TrackingResult:
    controller: str
    t_s: np.ndarray
    s_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    a_cmd_mps2: np.ndarray
    traction_n: np.ndarray
    braking_n: np.ndarray
    s_ref_m: np.ndarray
    v_ref_mps: np.ndarray
    kpis: RunKpis
    reference_energy_kJ: float
    stopped: bool
    saturated_steps: int
    invalid_input_steps: int
    meta: dict[str, Any] = field(default_factory=dict)
    atp_events: tuple = ()   # AtpEvent of each emergency brake, t_s in trip time

    @property
    def energy_excess_pct(self) -> float:
        return 100.0 * (self.kpis.energy_kJ / self.reference_energy_kJ - 1.0)

    def summary(self) -> dict[str, Any]:
        k = self.kpis
        return {
            "controller": self.controller,
            "arrival_time_error_s": k.arrival_time_error_s,
            "running_time_s": k.running_time_s,
            "energy_kJ": k.energy_kJ,
            "reference_energy_kJ": self.reference_energy_kJ,
            "energy_excess_pct": self.energy_excess_pct,
            "avg_jerk_mps3": k.avg_jerk_mps3,
            "p95_jerk_mps3": k.p95_abs_jerk_mps3,
            "avg_speed_error_mps": k.avg_speed_error_mps,
            "max_speed_error_mps": k.max_speed_error_mps,
            "stop_error_m": k.stop_error_m,
            "min_safety_margin_mps": k.min_safety_margin_mps,
            "stopped": self.stopped,
            "saturated_steps": self.saturated_steps,
            "invalid_input_steps": self.invalid_input_steps,
            "atp_interventions": len(self.atp_events),
        }


DEPARTURE_LAGS = 5.0  # traction built up over 5 tau before the brake releases (99.3 %)


def departure_lead_s(params: PlantParams) -> float:
    """How long before the departure the controller starts (and the holding brake holds):
    T_d + 5 tau, so the traction effort commanded ahead is 99.3 % built up at t = 0."""
    return params.delay_s + DEPARTURE_LAGS * params.lag_s


def run_closed_loop(profile: SpeedProfile, controller: Controller, plant: TrainPlant, *,
                    limit: SpeedCurve | None = None, dwell_s: float = 2.0,
                    max_overrun_s: float = 60.0,
                    reference: ReferenceTable | None = None,
                    lead_s: float | None = None) -> TrackingResult:
    """Track `profile` from standstill at its start; see the module docstring. The stop
    error is measured against the last station of the plant's line."""
    require(math.isfinite(dwell_s) and dwell_s >= 0, "dwell_s", dwell_s, "a time >= 0 s",
            "run_closed_loop")
    require(math.isfinite(max_overrun_s) and max_overrun_s >= 0, "max_overrun_s",
            max_overrun_s, "a time >= 0 s", "run_closed_loop")
    dt = plant.params.dt_s
    lead = departure_lead_s(plant.params) if lead_s is None else lead_s
    require(math.isfinite(lead) and 0 <= lead <= 60.0, "lead_s", lead, "a lead in [0, 60] s",
            "run_closed_loop")
    lead_steps = int(round(lead / dt))
    ref = reference or ReferenceTable.from_profile(profile, dt)
    controller.reset()
    state = plant.reset(s0_m=float(profile.s_m[0]), v0_mps=float(profile.v_mps[0]),
                        hold_s=lead_steps * dt)
    t_end = ref.end_time_s
    n_max = int(math.ceil((t_end + max_overrun_s) / dt)) + 1 + lead_steps
    dwell_steps = max(1, int(round(dwell_s / dt)))
    # The states as the plant returns them (list.append is ~20x cheaper per step than
    # array.extend of the tuple); flattened once at the end.
    states: list[TrainState] = []
    commands = array("d")
    saturated = invalid = 0
    still, stopped, moved = 0, False, False
    step_ctrl, step_plant = controller.step, plant.step
    keep_state, keep_command = states.append, commands.append
    for k in range(-lead_steps, 0):  # commands sent ahead of the departure
        c = step_ctrl(k * dt, state.s_measured_m, state.v_measured_mps, ref)
        state = step_plant(c.a_cmd_mps2)
    keep_state(state)
    # Tuple indices rather than field names in the hot loop: TrainState is (t, s, v, a,
    # traction, braking, a_c, s_measured, v_measured), Command is (a_cmd, status).
    for k in range(n_max):
        t = k * dt
        c = step_ctrl(t, state[7], state[8], ref)
        u, status = c
        if status is not STATUS_OK:
            saturated += status == STATUS_SATURATED
            invalid += status == STATUS_INVALID_INPUT
        v = state[2]
        keep_command(u)
        state = step_plant(u)
        keep_state(state)  # the state at t_k+1 and the forces applied over [t_k, t_k+1)
        if v <= 0.0 and state[2] <= 0.0:
            still += 1  # at rest: counts once the train has departed
            if still >= dwell_steps and t >= t_end and moved:
                stopped = True
                break
        else:
            still, moved = 0, True
    width = len(TrainState._fields)
    cols = np.fromiter(chain.from_iterable(states), dtype=np.float64,
                       count=width * len(states)).reshape(-1, width)
    # The KPIs as the recorded-run report computes them (one implementation for both).
    from metro_ato.analysis.tracking import summarize_tracking  # noqa: PLC0415 (import cycle)
    return summarize_tracking(
        controller.name, cols, np.frombuffer(commands, dtype=float), profile, plant.vehicle,
        plant.line, dt, stopped=stopped, still=still if stopped else 0, limit=limit,
        saturated=saturated, invalid=invalid,
        meta={"delay_s": plant.params.delay_s, "lag_s": plant.params.lag_s, "dt_s": dt},
        atp_events=tuple(e._replace(t_s=e.t_s - lead_steps * dt) for e in plant.atp_events))
