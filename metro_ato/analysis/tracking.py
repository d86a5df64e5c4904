"""Tracking KPIs (Table 9) from a step log, shared by the core closed loop and the recordings.

A log is `states` (N + 1 rows of TrainState fields: t, s, v, a, traction, braking, ...): the
state at each step start k = 0..N, where row k + 1 also holds the acceleration and forces
applied over [t_k, t_k+1); and `commands` (N values). When the run ended at standstill, the
last `still` steps were spent standing at the platform: the series is cut where that final
standstill began, which is the arrival time.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from metro_ato.control.base import reference_end_time_s, resample_profile
from metro_ato.control.closed_loop import TrackingResult
from metro_ato.control.reference import profile_energy_j
from metro_ato.metrics import run_kpis
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.profile import SpeedProfile
from metro_ato.safety.limits import SpeedCurve


def trailing_standstill(states: np.ndarray, dt_s: float, t_end_s: float) -> int:
    """Steps at the end of the log with v = 0 before and after: the final standstill, which
    may begin before the reference's end `t_end_s` (an early arrival counts as early)."""
    v = states[:, 2]
    still = 0
    for k in range(len(states) - 2, -1, -1):
        if v[k] <= 0.0 and v[k + 1] <= 0.0:
            still += 1
        else:
            break
    return still


def summarize_tracking(controller: str, states: np.ndarray, commands: np.ndarray,
                       profile: SpeedProfile, vehicle: Vehicle, line: Line, dt_s: float, *,
                       stopped: bool, still: int, limit: SpeedCurve | None = None,
                       saturated: int = 0, invalid: int = 0,
                       meta: dict[str, Any] | None = None,
                       atp_events: tuple = ()) -> TrackingResult:
    before, after = states[:-1], states[1:]
    t_all = np.arange(len(before)) * dt_s
    end = len(before) - still if stopped else len(before) - 1
    end = max(end, 1)
    sl = slice(0, end + 1)
    t_a, s_a, v_a = t_all[sl], before[sl, 1], before[sl, 2]
    a_a, tr_a, br_a = after[sl, 3].copy(), after[sl, 4].copy(), after[sl, 5].copy()
    cmd_a = np.asarray(commands[: end + 1], dtype=float)
    t_end = reference_end_time_s(profile, dt_s)  # as the controller's table ends
    sr_a, vr_a, _ = resample_profile(profile, t_a + float(profile.t_s[0]))
    vr_a = np.where(t_a >= t_end, 0.0, vr_a)
    a_a[-1] = tr_a[-1] = br_a[-1] = 0.0
    kpis = run_kpis(t_a, s_a, v_a, a_a, tr_a, planned_time_s=profile.running_time_s,
                    stop_position_m=line.stations[-1].position_m,  # the station, not the plan
                    limit_at=limit.at if limit is not None else None, v_ref_mps=vr_a)
    ref_energy = profile_energy_j(profile, vehicle, line) / 1e3
    return TrackingResult(controller, t_a, s_a, v_a, a_a, cmd_a, tr_a, br_a, sr_a, vr_a,
                          kpis, ref_energy, stopped, saturated, invalid, dict(meta or {}),
                          tuple(atp_events))
