"""The result of a tracked trip and its KPIs (Table 9), from a step log: one computation for
the core closed loop and for a recorded run (`analysis/report.py`).

A log is `states` (N + 1 rows of TrainState fields: t, s, v, a, traction, braking, ...): the
state at each step start k = 0..N, where row k + 1 also holds the acceleration and forces
applied over [t_k, t_k+1); and `commands` (N values). When the run ended at standstill, the
last `still` steps were spent standing at the platform: the series is cut where that final
standstill began, which is the arrival time.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from metro_ato.control.base import reference_end_time_s, resample_profile
from metro_ato.control.reference import profile_energy_j
from metro_ato.metrics import RunKpis, run_kpis
from metro_ato.model.energy import vehicle_electrical_energy
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.profile import SpeedProfile
from metro_ato.safety.limits import SpeedCurve


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """A tracked trip: the time series, its KPIs and what the ATO had to do."""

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
            "electrical_drawn_kJ": k.electrical_drawn_kJ,
            "regenerated_kJ": k.regenerated_kJ,
            "auxiliary_kJ": k.auxiliary_kJ,
            "net_electrical_kJ": k.net_electrical_kJ,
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
            "guarded_steps": int(self.meta.get("guarded_steps", 0)),
        }


def trailing_standstill(states: np.ndarray) -> int:
    """Steps at the end of the log with v = 0 before and after: the final standstill (which
    may begin before the reference's end: an early arrival counts as early)."""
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
    """The TrackingResult of a step log (see the module docstring)."""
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
                    limit_at=limit.at if limit is not None else None, v_ref_mps=vr_a,
                    electrical=vehicle_electrical_energy(vehicle, s_a, v_a, tr_a, br_a,
                                                         float(t_a[-1] - t_a[0])))
    ref_energy = profile_energy_j(profile, vehicle, line) / 1e3
    return TrackingResult(controller, t_a, s_a, v_a, a_a, cmd_a, tr_a, br_a, sr_a, vr_a,
                          kpis, ref_energy, stopped, saturated, invalid, dict(meta or {}),
                          tuple(atp_events))
