"""Tracking plots like Figs. 19-23: speed against the reference, speed error, commanded and
actual acceleration, cumulative traction energy."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from metro_ato.control.closed_loop import TrackingResult
from metro_ato.viz.figures import new_figure, save


def plot_tracking(results: Sequence[TrackingResult], path: str, title: str = "",
                  energy: bool = False,
                  reference_work: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """One run or several (compared): speed, speed error, acceleration (+ cumulative traction
    energy, with the reference's `(t_s, work_j)` when given, as Fig. 23)."""
    rows = 4 if energy else 3
    fig, axes = new_figure(rows, 2.6)
    first = results[0]
    axes[0].plot(first.t_s, first.v_ref_mps * 3.6, "k--", lw=1.2, label="reference")
    for r in results:
        label = r.controller if len(results) > 1 else "train"
        axes[0].plot(r.t_s, r.v_mps * 3.6, lw=1.0, label=label)
        axes[1].plot(r.t_s, r.v_mps - r.v_ref_mps, lw=0.9, label=label)
        axes[2].plot(r.t_s, r.a_mps2, lw=0.9, label=f"{label} actual")
        if len(results) == 1:
            axes[2].plot(r.t_s, r.a_cmd_mps2, lw=0.8, alpha=0.7, label="commanded")
        if energy:
            work = np.concatenate([[0.0], np.cumsum(np.maximum(r.traction_n[:-1], 0.0)
                                                    * np.diff(r.s_m))]) / 1e6
            axes[3].plot(r.t_s, work, lw=1.0, label=f"{label} {work[-1]:.1f} MJ")
    if energy and reference_work is not None:
        t_ref, work_ref = reference_work
        axes[3].plot(t_ref, work_ref / 1e6, "k--", lw=1.0,
                     label=f"reference {work_ref[-1] / 1e6:.1f} MJ")
    axes[0].set_ylabel("speed [km/h]")
    axes[1].set_ylabel("speed error [m/s]")
    axes[2].set_ylabel("acceleration [m/s^2]")
    axes[2].set_xlabel("time [s]")
    if energy:
        axes[3].set_ylabel("traction energy [MJ]")
        axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    if title:
        axes[0].set_title(title)
    save(fig, path)
