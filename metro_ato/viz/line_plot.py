"""Fig. 9: fixed, EBI, warning and safety speed limits with the gradient, over distance."""
from __future__ import annotations

import numpy as np

from metro_ato.model.line import Line
from metro_ato.safety.limits import SafetyLimits
from metro_ato.sim.flat_out import SpeedCeiling
from metro_ato.viz.figures import new_figure, save


def plot_line_limits(line: Line, limits: SafetyLimits, path: str,
                     fastest: SpeedCeiling | None = None) -> None:
    """The fixed, EBI and warning/safety limits over the gradient, like the paper's Fig. 9."""
    fig, (ax, axg) = new_figure(2, 3.6)
    s = limits.fixed.s_m
    ax.plot(s, limits.fixed.v_mps * 3.6, "k-", lw=1.6, label="fixed speed limit")
    ax.plot(s, limits.ebi.v_mps * 3.6, "r--", lw=1.0, label="EBI curve")
    ax.plot(s, limits.safety.v_mps * 3.6, "b-", lw=1.3,
            label=f"warning = safety limit (buffers {limits.train_length_m:g} m)")
    if fastest is not None:
        ax.plot(fastest.s_m, fastest.v_mps * 3.6, color="tab:green", lw=0.9,
                label=f"fastest run under safety limit ({fastest.running_time_s:.1f} s)")
    ax.set_ylabel("speed [km/h]")
    ax.set_ylim(0, max(limits.fixed.v_mps.max() * 3.6 * 1.15, 10))
    ax.legend(loc="lower center", fontsize=8)
    ax.set_title(line.name)
    ax.grid(alpha=0.3)
    grid = np.linspace(0.0, line.length_m, 2000)
    axg.step(grid, line.gradient_permille_at(grid), where="post", color="tab:brown")
    axg.set_ylabel("gradient [per mille]")
    axg.set_xlabel("distance [m]")
    axg.grid(alpha=0.3)
    save(fig, path)
