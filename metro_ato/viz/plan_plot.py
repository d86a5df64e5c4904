"""Figs. 15-18: a planned speed profile over distance with the fixed and safety limits, and
its cumulative traction energy."""
from __future__ import annotations

import numpy as np

from metro_ato.viz.figures import new_figure, save


def plot_plan(problem, result, path: str) -> None:
    """Planned profiles over distance with their limits."""
    track = problem.track
    limits = track.limits
    fig, (ax, axe) = new_figure(2, 3.6)
    ax.plot(limits.fixed.s_m, limits.fixed.v_mps * 3.6, "k-", lw=1.4, label="fixed speed limit")
    ax.plot(limits.safety.s_m, limits.safety.v_mps * 3.6, "b--", lw=1.1, label="safety limit")
    p = result.profile
    ax.plot(p.s_m, p.v_mps * 3.6, color="tab:red", lw=1.5,
            label=f"{result.method}: {result.energy_j / 1e3:,.0f} kJ, {result.running_time_s:.1f} s")
    ax.set_ylabel("speed [km/h]")
    ax.set_ylim(0, limits.fixed.v_mps.max() * 3.6 * 1.15)
    ax.set_title(f"{problem.line.name}, T = {problem.trip_time_s:g} s")
    ax.legend(loc="lower center", fontsize=8)
    ax.grid(alpha=0.3)
    work = np.concatenate([[0.0], np.cumsum(result.traction_n[:-1] * np.diff(p.s_m))])
    axe.plot(p.s_m, work / 1e3, color="tab:green")
    axe.set_ylabel("cumulative traction energy [kJ]")
    axe.set_xlabel("distance [m]")
    axe.grid(alpha=0.3)
    save(fig, path)
