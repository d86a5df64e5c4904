"""KPIs of a run as pure functions of its samples (paper Eq. 11-17, Tables 6 and 9).

Sample j's acceleration and forces act on [t_j, t_{j+1}) (as `metro_ato.sim.Run` stores them).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from metro_ato.model.energy import ElectricalEnergy
from metro_ato.units import j_to_kwh


def traction_energy_j(s_m: ArrayLike, traction_n: ArrayLike) -> float:
    """E = sum_j F_j X_j (Eq. 11-13): traction work at the wheel [J]; braking adds nothing."""
    s = np.asarray(s_m, dtype=float)
    f = np.asarray(traction_n, dtype=float)
    return float(np.sum(np.maximum(f[:-1], 0.0) * np.diff(s)))


def running_time_s(t_s: ArrayLike) -> float:
    """Time from the departure to the arrival of a sampled run."""
    t = np.asarray(t_s, dtype=float)
    return float(t[-1] - t[0])


def arrival_time_error_s(planned_time_s: float, actual_time_s: float) -> float:
    """T_error = T_D - T_R (Eq. 14): positive when the train arrives early."""
    return float(planned_time_s - actual_time_s)


def jerk_mps3(t_s: ArrayLike, a_mps2: ArrayLike) -> np.ndarray:
    """da/dt between consecutive steps (Eq. 16)."""
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    if len(t) < 3:
        return np.zeros(0)
    # a[j] holds on [t_j, t_{j+1}); it changes to a[j+1] at t_{j+1}, over the mean step there.
    width = 0.5 * (np.diff(t)[:-1] + np.diff(t)[1:])
    return np.diff(a[:-1]) / np.maximum(width, 1e-9)


def average_jerk_mps3(t_s: ArrayLike, a_mps2: ArrayLike) -> float:
    """Mean |da/dt| over the run (Table 6's "average acceleration rate"): the total variation
    of the acceleration divided by the running time, so it does not depend on the step."""
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(a_mps2, dtype=float)
    duration = running_time_s(t)
    if duration <= 0.0 or len(a) < 3:
        return 0.0
    return float(np.sum(np.abs(np.diff(a[:-1]))) / duration)


def speed_errors_mps(v_mps: ArrayLike, v_ref_mps: ArrayLike) -> np.ndarray:
    """|v - v_ref| at each sample (both on the same time base)."""
    return np.abs(np.asarray(v_mps, dtype=float) - np.asarray(v_ref_mps, dtype=float))


def stop_error_m(final_position_m: float, stop_position_m: float) -> float:
    """Signed stopping error: > 0 overshoot, < 0 short of the stop."""
    return float(final_position_m - stop_position_m)


def min_safety_margin_mps(s_m: ArrayLike, v_mps: ArrayLike, limit_at) -> float:
    """Smallest limit(s) - v over the run; negative means the limit was crossed."""
    s = np.asarray(s_m, dtype=float)
    return float(np.min(np.asarray(limit_at(s)) - np.asarray(v_mps, dtype=float)))


@dataclass(frozen=True)
class RunKpis:
    """The KPIs of a run (Table 9 and more)."""
    running_time_s: float
    arrival_time_error_s: float
    energy_kJ: float
    energy_kWh: float
    avg_jerk_mps3: float
    max_abs_jerk_mps3: float
    p95_abs_jerk_mps3: float
    avg_speed_error_mps: float
    max_speed_error_mps: float
    stop_error_m: float
    min_safety_margin_mps: float
    # energy at the current collector (model/energy.py); NaN when the run's train is unknown
    electrical_drawn_kJ: float = float("nan")
    regenerated_kJ: float = float("nan")
    auxiliary_kJ: float = float("nan")
    net_electrical_kJ: float = float("nan")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def run_kpis(t_s: ArrayLike, s_m: ArrayLike, v_mps: ArrayLike, a_mps2: ArrayLike,
             traction_n: ArrayLike, *, planned_time_s: float, stop_position_m: float,
             limit_at=None, v_ref_mps: ArrayLike | None = None,
             electrical: ElectricalEnergy | None = None) -> RunKpis:
    """All KPIs of one run (Tables 6 and 9, plus the maxima, the safety margin and, given
    `electrical`, the energy at the current collector)."""
    energy = traction_energy_j(s_m, traction_n)
    jerk = np.abs(jerk_mps3(t_s, a_mps2))
    errors = speed_errors_mps(v_mps, v_ref_mps) if v_ref_mps is not None else np.zeros(1)
    s = np.asarray(s_m, dtype=float)
    return RunKpis(
        running_time_s=running_time_s(t_s),
        arrival_time_error_s=arrival_time_error_s(planned_time_s, running_time_s(t_s)),
        energy_kJ=energy / 1e3,
        energy_kWh=j_to_kwh(energy),
        avg_jerk_mps3=average_jerk_mps3(t_s, a_mps2),
        max_abs_jerk_mps3=float(jerk.max()) if jerk.size else 0.0,
        p95_abs_jerk_mps3=float(np.percentile(jerk, 95)) if jerk.size else 0.0,
        avg_speed_error_mps=float(np.mean(errors)),
        max_speed_error_mps=float(np.max(errors)),
        stop_error_m=stop_error_m(float(s[-1]), stop_position_m),
        min_safety_margin_mps=(min_safety_margin_mps(s_m, v_mps, limit_at)
                               if limit_at is not None else float("nan")),
        **(electrical.kpis() if electrical is not None else {}),
    )
