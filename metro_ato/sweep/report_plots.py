"""The plots of a sweep report (matplotlib, Agg): each drawn when the study varies what it
shows, over the rows without an error."""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from metro_ato.sweep.params import ERROR_COLUMN  # noqa: E402

MAX_PANELS = 6


def sort_key(value: Any) -> tuple:
    """Numbers in order, then everything else by its text."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (0, value, "")
    if isinstance(value, tuple):
        return (0, value, "")
    return (1, 0, str(value))


def _ok(cols: dict[str, list], column: str) -> list[int]:
    return [k for k in range(len(cols["point"]))
            if cols[ERROR_COLUMN][k] is None and cols.get(column, [None] * (k + 1))[k]
            is not None]


def draw_plots(record: dict[str, Any], cols: dict[str, list], folder: Path) -> list[Path]:
    """The plots the varied fields of a study call for, written to `folder`."""
    varied = set(record.get("varied", []))
    files = []
    if {"delay_s", "lag_s"} <= varied and "stop_error_m" in cols:
        files.append(stop_error_over_delay_lag(cols, folder / "stop_error_delay_lag.png"))
    if "avg_speed_error_mps" in cols and _ok(cols, "avg_speed_error_mps"):
        files.append(speed_error_by_controller(cols, folder / "speed_error_by_controller.png"))
    energy = "plan_energy_kJ" if "plan_energy_kJ" in cols else "energy_kJ"
    if varied & {"trip_time_s", "trip_time_factor"} and energy in cols and _ok(cols, energy):
        files.append(energy_over_trip_time(cols, energy, folder / "energy_trip_time.png"))
    return files


def _panels(cols: dict[str, list], rows: list[int]) -> dict[Any, list[int]]:
    """Rows per controller (one panel each), or all in one."""
    by: dict[Any, list[int]] = defaultdict(list)
    for k in rows:
        by[cols["controller"][k] if "controller" in cols else "all"].append(k)
    return dict(list(by.items())[:MAX_PANELS])


def stop_error_over_delay_lag(cols: dict[str, list], path: Path) -> Path:
    """Median |stop error| over the T_d x tau grid, one panel per controller."""
    rows = _ok(cols, "stop_error_m")
    delays = sorted({cols["delay_s"][k] for k in rows})
    lags = sorted({cols["lag_s"][k] for k in rows})
    panels = _panels(cols, rows)
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels) + 0.8, 3.4),
                             squeeze=False, constrained_layout=True)
    grids = {}
    for name, index in panels.items():
        cells: dict[tuple, list[float]] = defaultdict(list)
        for k in index:
            cells[(cols["lag_s"][k], cols["delay_s"][k])].append(abs(cols["stop_error_m"][k]))
        grids[name] = np.array([[np.median(cells[(lag, d)]) if cells[(lag, d)] else np.nan
                                 for d in delays] for lag in lags])
    top = max(float(np.nanmax(g)) for g in grids.values()) or 1.0
    image = None
    for ax, (name, grid) in zip(axes[0], grids.items()):
        image = ax.imshow(grid, origin="lower", cmap="viridis", vmin=0.0, vmax=top,
                          aspect="auto")
        ax.set_xticks(range(len(delays)), [f"{d:g}" for d in delays])
        ax.set_yticks(range(len(lags)), [f"{lag:g}" for lag in lags])
        ax.set_xlabel("transport delay T_d [s]")
        ax.set_ylabel("lag tau [s]")
        ax.set_title(str(name))
        for (i, j), value in np.ndenumerate(grid):
            if np.isfinite(value):
                ax.text(j, i, f"{value:.3g}", ha="center", va="center", fontsize=7,
                        color="white" if value < 0.6 * top else "black")
    fig.colorbar(image, ax=axes[0].tolist(), label="median |stop error| [m]")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def speed_error_by_controller(cols: dict[str, list], path: Path) -> Path:
    """Distributions of the average and the maximum speed error, per controller."""
    rows = _ok(cols, "avg_speed_error_mps")
    panels = _panels(cols, rows)
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), constrained_layout=True)
    for ax, column, label in ((axes[0], "avg_speed_error_mps", "average speed error [m/s]"),
                              (axes[1], "max_speed_error_mps", "maximum speed error [m/s]")):
        data = [[cols[column][k] for k in index] for index in panels.values()]
        ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops={"markersize": 2})
        ax.set_xticks(range(1, len(panels) + 1), [str(n) for n in panels])
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(True, axis="y", alpha=0.3)
    counts = ", ".join(f"{name} {len(index)}" for name, index in panels.items())
    fig.suptitle(f"speed error per controller (whiskers 5-95 %; runs: {counts})", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def energy_over_trip_time(cols: dict[str, list], energy: str, path: Path) -> Path:
    """Energy over trip time, one line per section (colour) and method (line style)."""
    rows = _ok(cols, energy)
    lines: dict[tuple, list[int]] = defaultdict(list)
    for k in rows:
        section = f"{cols['from_stop'][k]}-{cols['to_stop'][k]}"
        lines[(section, cols["method"][k] if "method" in cols else "")].append(k)
    sections = sorted({s for s, _ in lines}, key=lambda s: tuple(map(int, s.split("-"))))
    methods = sorted({m for _, m in lines}, key=sort_key)
    colours = plt.cm.tab20(np.linspace(0, 1, max(len(sections), 2)))
    styles = ("-", "--", ":", "-.")
    fig, ax = plt.subplots(figsize=(9.0, 5.0), constrained_layout=True)
    for (section, method), index in sorted(lines.items()):
        index = sorted(index, key=lambda k: cols["trip_time_s"][k])
        c = colours[sections.index(section)]
        ax.plot([cols["trip_time_s"][k] for k in index],
                [cols[energy][k] / 1e3 for k in index], styles[methods.index(method) % 4],
                color=c, marker=".", markersize=4,
                label=f"{section}" if method == methods[0] else None)
    for m, style in zip(methods, styles):
        ax.plot([], [], style, color="0.3", label=f"method {m}" if m else None)
    ax.set_xlabel("trip time T_D [s]")
    ax.set_ylabel("traction energy [MJ]")
    ax.grid(True, alpha=0.3)
    ax.legend(title="section", fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
