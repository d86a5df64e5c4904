"""Drive planned profiles through the project's simulator and check them (metro_ato.sim).

Each cell of a plan has a constant acceleration; the force it needs (the simulator's
resistance averaged over the cell, as the planner books it) becomes a control factor mu of the
envelope at the cell's start (Eq. 3, 5, as the planner reads it) and the cells are driven with
`simulate_phases`, which refuses mu > 1. The simulated running time and traction energy
(Eq. 11-13) are compared with what the plan states, and the simulated speed with the safety
limit of the whole journey line (Sec. 4.1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from metro_ato.journey.planner import JourneyPlan
from metro_ato.metrics import traction_energy_j
from metro_ato.model.dynamics import (max_braking_force_n, max_traction_force_n,
                                      total_resistance_n)
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.profile import SpeedProfile
from metro_ato.safety import compute_safety_limits
from metro_ato.safety.limits import SpeedCurve
from metro_ato.sim import Mode, Phase, simulate_phases


CELL_SAMPLES = 16   # sub-cells of the resistance mean of each planned cell


@dataclass(frozen=True)
class Resimulation:
    """A journey's plan against its cell-by-cell re-simulation."""
    planned_time_s: float
    planned_energy_j: float
    simulated_time_s: float
    simulated_energy_j: float
    worst_control_factor: float   # largest mu the plan needs (> 1: beyond the envelope)
    min_safety_margin_mps: float  # least safety limit - simulated speed

    @property
    def time_error(self) -> float:
        return self.simulated_time_s / self.planned_time_s - 1.0

    @property
    def energy_error(self) -> float:
        return self.simulated_energy_j / max(self.planned_energy_j, 1.0) - 1.0


def resimulate(vehicle: Vehicle, line: Line, profile: SpeedProfile, planned_energy_j: float,
               limit: SpeedCurve, offset_m: float = 0.0) -> Resimulation:
    """Drive `profile` (positions 0.. on `line`) cell by cell; `limit` is read at
    `offset_m` + position."""
    s, v, a = profile.s_m - profile.s_m[0], profile.v_mps, profile.a_mps2
    need = (vehicle.effective_mass_kg * a[:-1]
            + cell_mean_resistance_n(vehicle, line, s, v))
    f_trac = max_traction_force_n(vehicle, line, s[:-1], v[:-1])
    f_brake = max_braking_force_n(vehicle, line, s[:-1], v[:-1])
    mu_t = np.where(need > 0, need / np.maximum(f_trac, 1e-9), 0.0)
    mu_b = np.where(need < 0, -need / np.maximum(f_brake, 1e-9), 0.0)
    phases = []
    moving_end = v[-1] > 1e-6     # a leg that ends at a passing point: stop at its end
    for k in range(len(s) - 1):
        end = float(s[k + 1]) if k < len(s) - 2 or moving_end else float("inf")
        if need[k] > 1e-6:
            phases.append(Phase(Mode.TRACTION, min(mu_t[k], 1.0), until_s_m=end))
        elif need[k] < -1e-6:   # the last braking cell of a moving end ends at its speed
            speed = float(v[-1]) if moving_end and k == len(s) - 2 else None
            phases.append(Phase(Mode.BRAKE, min(mu_b[k], 1.0), until_s_m=end,
                                until_v_mps=speed))
        else:
            phases.append(Phase(Mode.COAST, 0.0, until_s_m=end))
    run = simulate_phases(vehicle, line, phases, dt_s=10.0, v0_mps=float(v[0]))
    margin = float(np.min(limit.at(run.s_m + offset_m) - run.v_mps))
    return Resimulation(profile.running_time_s, planned_energy_j, run.running_time_s,
                        traction_energy_j(run.s_m, run.traction_n),
                        float(max(mu_t.max(), mu_b.max())), margin)


def cell_mean_resistance_n(vehicle: Vehicle, line: Line, s_m: np.ndarray, v_mps: np.ndarray,
                           samples: int = CELL_SAMPLES) -> np.ndarray:
    """Mean of the resistance (Eq. 4-7) over each cell [s_k, s_k+1] of a profile, by the
    midpoint rule on `samples` sub-cells, v^2 linear in s inside a cell (constant
    acceleration), gradient changes inside a cell included."""
    frac = (np.arange(samples) + 0.5) / samples
    s0, s1 = s_m[:-1, None], s_m[1:, None]
    e0, e1 = v_mps[:-1, None] ** 2, v_mps[1:, None] ** 2
    s = s0 + frac * (s1 - s0)
    v = np.sqrt(np.maximum(e0 + frac * (e1 - e0), 0.0))
    return total_resistance_n(vehicle, line, s.ravel(), v.ravel()).reshape(s.shape).mean(axis=1)


def verify_plan(plan: JourneyPlan, vehicle: Vehicle | None = None) -> list[Resimulation]:
    """Every leg of `plan` re-simulated against the journey line's safety limit."""
    vehicle = vehicle or plan.template.vehicle
    limit = compute_safety_limits(vehicle, plan.journey.line).safety
    return [resimulate(vehicle, plan.journey.line.between(leg.start_m, leg.leg.end_m),
                       leg.profile, leg.energy_j, limit, leg.start_m) for leg in plan.legs]
