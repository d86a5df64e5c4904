"""Reference + supervised controller + plant -> time series and the KPIs of Table 9.

The core trip the node graph runs too: `PlantTrip` (plant/trip.py: the departure lead, the
steps, the end of the trip) and `Supervisor` (control/supervision.py: stale input, the safe
command, recovery after an ATP brake). Step k: the supervisor answers the measured state at t_k
with a command, the plant applies it over [t_k, t_k+1). Samples follow `metro_ato.metrics`:
s, v at t_k; a, forces and command on [t_k, t_k+1). The series is cut where the final
standstill began: the arrival time. Nothing moves before t = 0.
"""
from __future__ import annotations

import math
from itertools import chain

import numpy as np

from metro_ato.control.base import Controller, ReferenceTable
from metro_ato.control.overspeed import guard_for
from metro_ato.control.supervision import CODE_INVALID_INPUT, CODE_SATURATED, Supervisor
from metro_ato.control.tracking_result import TrackingResult, summarize_tracking
from metro_ato.errors import require
from metro_ato.plant.train_plant import TrainPlant, TrainState
from metro_ato.plant.trip import PlantTrip
from metro_ato.profile import SpeedProfile
from metro_ato.safety.limits import SpeedCurve

__all__ = ["TrackingResult", "run_closed_loop"]


def run_closed_loop(profile: SpeedProfile, controller: Controller, plant: TrainPlant, *,
                    limit: SpeedCurve | None = None, dwell_s: float = 2.0,
                    max_overrun_s: float = 60.0,
                    reference: ReferenceTable | None = None,
                    lead_s: float | None = None, guard: bool = True) -> TrackingResult:
    """Track `profile` from standstill at its start; see the module docstring. The stop
    error is measured against the last station of the plant's line. `reference`: the
    profile's table, when the caller has it already; `guard`: the supervisor's overspeed
    guard on the nominal train (the controller's T_d and tau) under the limits the plant's
    ATP supervises."""
    require(math.isfinite(dwell_s) and dwell_s >= 0, "dwell_s", dwell_s, "a time >= 0 s",
            "run_closed_loop")
    require(math.isfinite(max_overrun_s) and max_overrun_s >= 0, "max_overrun_s",
            max_overrun_s, "a time >= 0 s", "run_closed_loop")
    dt = plant.params.dt_s
    trip = PlantTrip(plant, dwell_s=dwell_s, max_overrun_s=max_overrun_s)
    overspeed = None
    if guard:
        overspeed = guard_for(plant.vehicle, plant.line, controller.params.delay_s,
                              controller.params.lag_s, dt, plant.limits, plant.nominal_tables)
    supervisor = Supervisor(controller, profile, plant.vehicle, plant.line, dt, 1 << 30,
                            overspeed)
    if reference is not None:
        supervisor.reference = reference
    state = trip.depart(float(profile.s_m[0]), float(profile.v_mps[0]),
                        supervisor.reference.end_time_s, lead_s)
    saturated = invalid = 0
    # TrainState is (t, s, v, a, traction, braking, a_c, s_measured, v_measured).
    while not trip.finished:
        k = trip.k
        a_cmd = supervisor.command(k, k * dt, state[7], state[8], True,
                                   plant.emergency_braking)
        code = supervisor.code
        if code != 0 and k >= 0:
            saturated += code == CODE_SATURATED
            invalid += code == CODE_INVALID_INPUT
        state = trip.step_with(a_cmd, k)
    width = len(TrainState._fields)
    states = trip.states
    cols = np.fromiter(chain.from_iterable(states), dtype=np.float64,
                       count=width * len(states)).reshape(-1, width)
    stopped = trip.outcome == "arrived"
    lead = trip.lead_steps * dt
    return summarize_tracking(
        controller.name, cols, np.frombuffer(trip.commands, dtype=float), profile,
        plant.vehicle, plant.line, dt, stopped=stopped, still=trip.still if stopped else 0,
        limit=limit, saturated=saturated, invalid=invalid,
        meta={"delay_s": plant.params.delay_s, "lag_s": plant.params.lag_s, "dt_s": dt,
              "supervision_events": [e[0] for e in supervisor.take_events()],
              "guarded_steps": supervisor.guarded_steps},
        atp_events=tuple(e._replace(t_s=e.t_s - lead) for e in plant.atp_events))
