"""Integrate a sequence of driving modes with a fixed time step (paper Sec. 3.1, Eq. 9-13).

Each step holds the forces computed at its start (traction mu_t F_t,max, braking
mu_b F_b,max, Eq. 3 and 5), so the acceleration is constant inside a step and
X_j = v dt + a dt^2 / 2 (Eq. 12) is exact. A phase ends at a position or a speed; the step in
which that happens is cut at the exact crossing, so results do not depend on dt through the
switching points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Sequence

import numpy as np

from metro_ato.errors import require
from metro_ato.model.dynamics import total_resistance_n
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle


class Mode(IntEnum):
    """The driving mode of a step: traction, cruise, coast or brake."""
    TRACTION = 0
    CRUISE = 1
    COAST = 2
    BRAKE = 3
    EMERGENCY = 4  # emergency brake applied by the ATP (plant only)
    HOLD = 5       # standing still at the platform


@dataclass(frozen=True)
class Phase:
    """One driving mode until `until_s_m` is reached or the speed crosses `until_v_mps`.

    `mu` is the control factor mu_t or mu_b in [0, 1] (Eq. 3, 5). CRUISE holds `cruise_v_mps`
    (default: the speed on entry) with whatever traction or braking that takes, within the
    envelopes. A speed target ends the phase when the speed reaches it, from either side.
    """

    mode: Mode
    mu: float = 1.0
    until_s_m: float = math.inf
    until_v_mps: float | None = None
    cruise_v_mps: float | None = None

    def __post_init__(self) -> None:
        require(0.0 <= self.mu <= 1.0, "mu", self.mu, "a control factor in [0, 1]", "Phase")
        require(not math.isnan(self.until_s_m), "until_s_m", self.until_s_m, "a position",
                "Phase")


@dataclass(frozen=True)
class Run:
    """A driven trip sampled in time; the forces and acceleration of sample j act on
    [t_j, t_{j+1}). `stopped` is True when the run ended at standstill in a braking phase."""

    t_s: np.ndarray
    s_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    traction_n: np.ndarray
    braking_n: np.ndarray
    mode: np.ndarray
    stopped: bool
    message: str = ""

    @property
    def running_time_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def final_position_m(self) -> float:
        return float(self.s_m[-1])


def _forces(vehicle: Vehicle, line: Line, phase: Phase, s: float, v: float,
            cruise_v: float) -> tuple[float, float, float]:
    """(traction, braking, resistance) [N] held over the next step."""
    resist = float(total_resistance_n(vehicle, line, s, v))
    m_eff = vehicle.effective_mass_kg

    def traction_max() -> float:
        force = float(vehicle.traction.force_n(v))
        if vehicle.max_acceleration_mps2 is not None:
            force = min(force, max(vehicle.max_acceleration_mps2 * m_eff + resist, 0.0))
        return force

    def braking_max() -> float:
        force = float(vehicle.braking.force_n(v))
        if vehicle.max_deceleration_mps2 is not None:
            force = min(force, max(vehicle.max_deceleration_mps2 * m_eff - resist, 0.0))
        return force

    if phase.mode == Mode.TRACTION:
        return phase.mu * traction_max(), 0.0, resist
    if phase.mode in (Mode.BRAKE, Mode.EMERGENCY):
        return 0.0, phase.mu * braking_max(), resist
    if phase.mode == Mode.CRUISE:
        # Hold cruise_v: cancel the resistance and close a small speed error in one second.
        need = resist + m_eff * (cruise_v - v) / 1.0
        if need >= 0.0:
            return min(need, traction_max()), 0.0, resist
        return 0.0, min(-need, braking_max()), resist
    return 0.0, 0.0, resist


def _first_crossing(s: float, v: float, a: float, dt: float, phase: Phase,
                    line_end_m: float) -> tuple[float, str]:
    """Time in (0, dt] at which the step crosses a phase end, or dt and '' if none."""
    best, why = dt, ""

    def consider(tau: float, reason: str) -> None:
        nonlocal best, why
        if 0.0 < tau <= best:
            best, why = tau, reason

    for target, reason in ((phase.until_s_m, "position"), (line_end_m, "line end")):
        if math.isfinite(target) and s + v * dt + 0.5 * a * dt * dt >= target > s:
            # Root of 0.5 a tau^2 + v tau - gap = 0 in (0, dt], in its stable form.
            gap = target - s
            tau = 2.0 * gap / (v + math.sqrt(max(v * v + 2.0 * a * gap, 0.0)))
            consider(tau, reason)
    v_end = v + a * dt
    if phase.until_v_mps is not None:
        goal = phase.until_v_mps
        if (v < goal <= v_end) or (v > goal >= v_end):
            consider((goal - v) / a, "speed")
    if v > 0.0 and v_end <= 0.0 and a < 0.0:
        consider(-v / a, "standstill")
    return best, why


def simulate_phases(vehicle: Vehicle, line: Line, phases: Sequence[Phase], dt_s: float = 0.1,
                    v0_mps: float = 0.0, s0_m: float = 0.0, t_max_s: float = 3600.0) -> Run:
    """Drive `phases` in order from (s0, v0) with time step `dt_s` (Eq. 9-13).

    The run ends at standstill, at the line end, after the last phase, or at `t_max_s`.
    """
    require(math.isfinite(dt_s) and 0 < dt_s <= 10, "dt_s", dt_s, "a step in (0, 10] s",
            "simulate_phases")
    require(len(phases) > 0, "phases", phases, "at least one phase", "simulate_phases")
    t, s, v = 0.0, float(s0_m), float(v0_mps)
    rows: list[tuple[float, ...]] = []
    index, cruise_v = 0, v if phases[0].cruise_v_mps is None else phases[0].cruise_v_mps
    stopped, message = False, "phases exhausted"
    while True:
        phase = phases[index]
        ft, fb, resist = _forces(vehicle, line, phase, s, v, cruise_v)
        a = (ft - fb - resist) / vehicle.effective_mass_kg  # Eq. 1
        if v <= 0.0 and a < 0.0:  # standing still: resistance cannot push the train back
            a, fb = 0.0, 0.0
        rows.append((t, s, v, a, ft, fb, int(phase.mode)))
        if v <= 0.0 and a <= 0.0 and phase.mode in (Mode.BRAKE, Mode.EMERGENCY, Mode.COAST,
                                                    Mode.CRUISE) and t > 0.0:
            stopped = phase.mode in (Mode.BRAKE, Mode.EMERGENCY)
            message = "standstill" if stopped else f"stalled in {phase.mode.name}"
            break
        if t >= t_max_s:
            message = "time limit reached"
            break
        tau, why = _first_crossing(s, v, a, dt_s, phase, line.length_m)
        s += v * tau + 0.5 * a * tau * tau
        v = max(v + a * tau, 0.0) if why != "standstill" else 0.0
        t += tau
        if why == "line end":
            rows.append((t, s, v, a, ft, fb, int(phase.mode)))
            message = "line end reached"
            break
        if why in ("position", "speed"):
            index += 1
            while index < len(phases) and phases[index].until_s_m <= s:
                index += 1   # a phase that ends where it starts, or before, is passed by
            if index == len(phases):
                rows.append((t, s, v, a, ft, fb, int(phase.mode)))
                break
            nxt = phases[index]
            cruise_v = nxt.cruise_v_mps if nxt.cruise_v_mps is not None else v
    cols = np.array(rows, dtype=float).T
    return Run(t_s=cols[0], s_m=cols[1], v_mps=cols[2], a_mps2=cols[3], traction_n=cols[4],
               braking_n=cols[5], mode=cols[6].astype(np.int8), stopped=stopped,
               message=message)
