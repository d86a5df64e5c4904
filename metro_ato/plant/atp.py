"""Automatic train protection (ATP) of the plant: supervision of the true speed against the
EBI curve (paper Sec. 4.1, Fig. 7) and the emergency brake (issue 6, Safety).

The EBI curve of `metro_ato.safety` is where a *generic* train must be given the emergency
brake so that it stays under the emergency braking curve, assuming the worst case of full
traction for `traction_cutoff_s`. Here the EBI curve itself must never be crossed, so the
ATP triggers earlier, by what the simulated train can still gain after the trigger:

1. detection: the check runs on the state at the end of every step; the reaction starts with
   the next step (one step `dt` at the current acceleration);
2. traction cut-off: the ATP acts on the drive directly (a hard-wired safety loop, not the
   ATO's command path, so no transport delay T_d), the traction force decays with the
   actuator lag tau: at most F_trigger / m * tau more speed;
3. brake build-up (`brake_build_up_s` of the vehicle's emergency brake): the service brake in
   force at the trigger is held and the train may coast, gaining at most the worst downhill
   pull of the next metres (`-min g_line`) for that long;
4. emergency brake: F_eb = m_true (1 + gamma_true) a_e(v), held until standstill; then the ATP
   releases and the ATO may drive on.

    trigger when  v + dv_max >= min EBI(s .. s + W) - margin,
    dv_max = max(a, 0) dt + F_t / m tau + max(-g_min - F_b / m, 0) (t_build + dt)

with W the distance the train can cover during stages 1-3 at the line's highest EBI speed.
Stage 4 decelerates at least as fast as the EBI curve falls in a braking region (the curve is
the emergency braking curve shifted ahead, built with the same a_e), so the speed stays
under it; the property tests of tests/plant/test_atp.py check the whole chain over random runs.
Everything is tabulated once on the EBI grid (1 m), so the check costs a few float
operations per step.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from mypy_extensions import mypyc_attr
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.safety.limits import SpeedCurve


class AtpEvent(NamedTuple):
    """One emergency brake intervention: where and why it was triggered, and its end."""

    step: int               # plant step (since reset) after which the ATP triggered
    t_s: float              # plant time of the trigger (since reset)
    s_m: float
    v_mps: float            # true speed at the trigger
    ebi_mps: float          # EBI at s_m
    supervised_mps: float   # the smallest EBI over the reaction distance ahead
    peak_bound_mps: float   # v + dv_max: what the train could still reach


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class AtpTables:
    """Supervision tables of one (true) train on one line: EBI minimum ahead and the worst
    line pull ahead, per grid cell; reaction constants."""

    def __init__(self, vehicle: Vehicle, line: Line, ebi: SpeedCurve, static_n,
                 effective_mass_kg: float, lag_s: float, dt_s: float,
                 margin_mps: float) -> None:
        s = np.asarray(ebi.s_m, dtype=float)
        v = np.asarray(ebi.v_mps, dtype=float)
        self.step_m = float(s[1] - s[0])
        self.inv_step = 1.0 / self.step_m
        brake = vehicle.emergency_brake
        self.build_up_s = brake.brake_build_up_s
        self.margin_mps = margin_mps
        reaction_s = dt_s + lag_s + brake.brake_build_up_s + dt_s
        self.reaction_s = reaction_s  # how long the line may pull before the brake acts
        window_m = float(np.max(v)) * reaction_s + 2.0 * self.step_m
        cells = int(math.ceil(window_m / self.step_m)) + 1
        # min over [k, k + cells]: a forward-looking window (origin shifted to the left).
        pair = np.minimum(v, np.append(v[1:], v[-1]))
        ahead = _min_ahead(pair, cells)
        self.ebi_ahead = ahead.tolist()
        self.trigger_mps = (ahead - margin_mps).tolist()  # v + gain at or above: brake
        self.ebi = v.tolist()
        # Line pull per unit effective mass (gradient + curves), worst over the same window.
        pull = np.asarray([static_n(x) for x in s]) / effective_mass_kg
        pull = np.minimum(pull, np.append(pull[1:], pull[-1]))
        self.pull_min = _min_ahead(pull, cells).tolist()
        self.last = len(s) - 1
        speeds = np.linspace(0.0, vehicle.max_speed_mps * 1.2 + 1.0, 512)
        self._eb_speeds_step = float(speeds[1])
        self._eb_decel = brake.deceleration_at(speeds).tolist()

    def cell(self, s_m: float) -> int:
        k = int(s_m * self.inv_step) if s_m > 0.0 else 0
        return k if k < self.last else self.last

    def eb_deceleration(self, v_mps: float) -> float:
        """a_e(v) of the vehicle's emergency brake [m/s^2] (step table, the lower side)."""
        i = int(v_mps / self._eb_speeds_step) if v_mps > 0.0 else 0
        table = self._eb_decel
        if i >= len(table) - 1:
            return table[-1]
        return min(table[i], table[i + 1])


def _min_ahead(values: np.ndarray, cells: int) -> np.ndarray:
    """out[k] = min(values[k : k + cells + 1]); the last value holds past the end."""
    padded = np.append(values, np.full(cells, values[-1]))
    return sliding_window_view(padded, cells + 1).min(axis=1)
