"""A planned journey: time-distance diagram with the windows, speed over distance with the
limits, and the energy of every section under each allocation."""
from __future__ import annotations

from typing import TYPE_CHECKING, Mapping

import numpy as np

from metro_ato.safety import compute_safety_limits
from metro_ato.viz.figures import new_figure, save

if TYPE_CHECKING:
    from metro_ato.journey.planner import JourneyPlan

COLOURS = {"optimal": "tab:green", "proportional": "tab:orange", "uniform": "tab:blue"}


def _windows(ax, journey) -> None:
    """Each window as a vertical bar at its position (open ends drawn as arrows)."""
    points = [(s.position_m, s.arrival) for s in journey.stops] + \
        [(s.position_m, s.departure) for s in journey.stops] + \
        [(p.position_m, p) for p in journey.passing_points]
    t_end = max((p.latest_s or p.earliest_s or 0.0) for _, p in points)
    for position, point in points:
        if not point.has_window:
            continue
        lo = point.earliest_s if point.earliest_s is not None else 0.0
        hi = point.latest_s if point.latest_s is not None else t_end * 1.05
        y = position / 1e3
        if hi - lo < 1.0:   # a time, not a window
            ax.plot([lo], [y], "k|", ms=12, mew=2, alpha=0.6)
        else:
            ax.plot([lo, hi], [y, y], color="k", lw=3, alpha=0.35, solid_capstyle="butt")
    ax.plot([], [], color="k", lw=3, alpha=0.35, label="time windows (| a fixed time)")


def plot_journey(plans: Mapping[str, "JourneyPlan"], main: str, path: str) -> None:
    """The figure of `plans[main]`, with the other allocations in `plans` beside it."""
    plan = plans[main]
    journey = plan.journey
    fig, (ax_t, ax_v, ax_e) = new_figure(3, 3.4, sharex=False)
    for rule, p in plans.items():
        arrays = p.arrays()
        ax_t.plot(arrays["t_s"], arrays["s_m"] / 1e3, color=COLOURS.get(rule), lw=1.0,
                  alpha=1.0 if rule == main else 0.6,
                  label=f"{rule}: {p.energy_j / 1e6:.1f} MJ")
    _windows(ax_t, journey)
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("position [km]")
    ax_t.set_title(f"{journey.name} ({journey.direction}), {plan.template.vehicle.name}")
    ax_t.legend(fontsize=8, loc="upper left")

    limits = compute_safety_limits(plan.template.vehicle, journey.line)
    ax_v.plot(limits.fixed.s_m / 1e3, limits.fixed.v_mps * 3.6, "k-", lw=1.0,
              label="line speed limit")
    ax_v.plot(limits.safety.s_m / 1e3, limits.safety.v_mps * 3.6, "b--", lw=0.9,
              label="safety limit")
    arrays = plan.arrays()
    ax_v.plot(arrays["s_m"] / 1e3, arrays["v_mps"] * 3.6, color=COLOURS.get(main), lw=1.2,
              label=f"{main} plan")
    ax_v.set_xlim(journey.stops[0].position_m / 1e3 - 0.1, journey.stops[-1].position_m / 1e3
                  + 0.1)
    ax_v.set_xlabel(f"position along {journey.line.name} [km]")
    ax_v.set_ylabel("speed [km/h]")
    ax_v.set_ylim(0, float(limits.fixed.v_mps.max()) * 3.6 * 1.15)
    ax_v.legend(fontsize=8, loc="lower center", ncol=3)

    n = len(plan.legs)
    width = 0.8 / max(len(plans), 1)
    for j, (rule, p) in enumerate(plans.items()):
        energy = np.array([leg.energy_j for leg in p.legs]) / 1e3
        ax_e.bar(np.arange(n) + (j - (len(plans) - 1) / 2) * width, energy, width,
                 color=COLOURS.get(rule), label=f"{rule} ({p.energy_j / 1e6:.2f} MJ)")
    ax_e.set_xticks(np.arange(n))
    ax_e.set_xticklabels([f"{leg.from_stop}\n{leg.to_stop}" for leg in plan.legs], fontsize=6)
    ax_e.set_ylabel("energy per section [kJ]")
    ax_e.legend(fontsize=8)
    for ax in (ax_t, ax_v, ax_e):
        ax.grid(alpha=0.3)
    save(fig, path)
