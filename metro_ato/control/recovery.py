"""A recovery reference: how a controller resumes a trip the train has fallen out of.

After a watchdog or ATP brake, a stale measurement or a controller restart, the train is at
(s0, v0), usually slower and later than its reference. Chasing the old timetable would ask for
speeds far above the plan; re-timing the old profile alone would ask a standing train for the
cruising speed at once. The recovery reference runs over distance as

    v_rec(s) = min(v_plan(s), v_acc(s)),   d(v_acc^2/2)/ds = share * a_max(s, v_acc),

the planned speed profile capped by an acceleration from the train's state at `share` (80 %)
of what its traction envelope gives against the resistance and the gradient there (Eq. 1),
so a controller can follow it with margin; it joins the plan where the two meet and keeps
the plan's braking to the stop. Time follows from constant acceleration on each segment. A delay recovered this way is
lost time (a new plan would be the next step); the KPIs still measure the original timetable.
"""
from __future__ import annotations

import math

import numpy as np

from metro_ato.errors import require
from metro_ato.model.dynamics import acceleration_mps2, max_traction_force_n
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.profile import SpeedProfile
from metro_ato.sim.modes import Mode

TRACTION_SHARE = 0.8
STEP_M = 1.0


def _accelerating(vehicle: Vehicle, line: Line, s: np.ndarray, v0: float,
                  share: float) -> np.ndarray:
    """v over the grid `s` when accelerating from v0 at `share` of the traction envelope."""
    v = np.empty_like(s)
    v[0] = v0
    for i in range(len(s) - 1):
        f = share * float(max_traction_force_n(vehicle, line, s[i], v[i]))
        a = float(acceleration_mps2(vehicle, line, s[i], v[i], f, 0.0))
        v[i + 1] = math.sqrt(max(v[i] ** 2 + 2.0 * a * (s[i + 1] - s[i]), 0.0))
    return v


def recovery_profile(plan: SpeedProfile, vehicle: Vehicle, line: Line, s0_m: float,
                     v0_mps: float, share: float = TRACTION_SHARE) -> SpeedProfile:
    """The recovery reference from (s0, v0) to the plan's stop, starting at t = 0."""
    require(math.isfinite(s0_m) and math.isfinite(v0_mps)
            and 0 <= v0_mps <= vehicle.max_speed_mps + 5.0, "s0_m/v0_mps", (s0_m, v0_mps),
            f"a finite position and a speed in [0, {vehicle.max_speed_mps + 5.0:g}] m/s (the "
            "train's top speed + 5)", "recovery_profile")
    require(math.isfinite(share) and 0 < share <= 1, "share", share, "a share in (0, 1]",
            "recovery_profile")
    stop = float(plan.s_m[-1])
    n = max(2, int(math.ceil(max(stop - s0_m, 0.0) / STEP_M)) + 1)
    s = np.linspace(min(s0_m, stop), stop, n)
    s_plan, first = np.unique(plan.s_m, return_index=True)
    # v^2 is linear in s under a constant force: interpolate the kinetic energy, not v
    v_plan = np.sqrt(np.interp(s, s_plan, np.square(plan.v_mps[first])))
    v = np.minimum(v_plan, _accelerating(vehicle, line, s, v0_mps, share))
    v[0], v[-1] = min(v0_mps, max(v[0], 0.0)), 0.0
    v = np.maximum(v, 0.0)
    ds = np.diff(s)
    v_sum = v[:-1] + v[1:]
    # a segment from rest to rest (a train that cannot start there) would take forever
    require(bool(np.all(v_sum > 1e-9)), "v0_mps", v0_mps, "a state the train can drive on "
            "from (it cannot start on this climb)", "recovery_profile")
    dt = 2 * ds / v_sum
    t = np.concatenate([[0.0], np.cumsum(dt)])
    a = np.append(np.diff(v) / dt, 0.0)
    mode = np.where(a > 1e-6, Mode.TRACTION, np.where(a < -1e-6, Mode.BRAKE, Mode.CRUISE))
    return SpeedProfile.from_arrays({"t_s": t, "s_m": s, "v_mps": v, "a_mps2": a,
                                     "mode": mode.astype(np.int8)}, source="recovery")
