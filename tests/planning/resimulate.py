"""Re-drive a planned profile through the foundation's simulator, cell by cell.

Each cell of the plan has a constant acceleration; the traction (or braking) it needs is
computed with the foundation's resistance, turned into a control factor mu of the
foundation's envelope (Eq. 3, 5), and driven with `simulate_phases` (which refuses mu > 1).
"""
from __future__ import annotations

import numpy as np

from metro_ato.model.dynamics import (max_braking_force_n, max_traction_force_n,
                                      total_resistance_n)
from metro_ato.sim import Mode, Phase, simulate_phases

ENVELOPE_TOLERANCE = 2e-3  # the planner reads the envelopes from 0.01 m/s tables


def phases_of(vehicle, line, profile):
    s, v, a = profile.s_m, profile.v_mps, profile.a_mps2
    need = vehicle.effective_mass_kg * a[:-1] + total_resistance_n(vehicle, line, s[:-1], v[:-1])
    f_trac = max_traction_force_n(vehicle, line, s[:-1], v[:-1])
    f_brake = max_braking_force_n(vehicle, line, s[:-1], v[:-1])
    mu_t = np.where(need > 0, need / np.maximum(f_trac, 1e-9), 0.0)
    mu_b = np.where(need < 0, -need / np.maximum(f_brake, 1e-9), 0.0)
    worst = float(max(mu_t.max(), mu_b.max()))
    phases = []
    for k in range(len(s) - 1):
        end = float(s[k + 1]) if k < len(s) - 2 else float("inf")
        if need[k] > 1e-6:
            phases.append(Phase(Mode.TRACTION, min(mu_t[k], 1.0), until_s_m=end))
        elif need[k] < -1e-6:
            phases.append(Phase(Mode.BRAKE, min(mu_b[k], 1.0), until_s_m=end))
        else:
            phases.append(Phase(Mode.COAST, 0.0, until_s_m=end))
    return phases, worst


def resimulate(vehicle, line, profile):
    """(Run, worst control factor) of the profile driven by the foundation's simulator."""
    phases, worst = phases_of(vehicle, line, profile)
    run = simulate_phases(vehicle, line, phases, dt_s=10.0, v0_mps=float(profile.v_mps[0]))
    return run, worst
