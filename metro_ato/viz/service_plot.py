"""A recorded line service: time-distance diagram (planned and driven, the +-5 s punctuality
band at every timetabled arrival and departure shaded) and speed over distance, along the
track (a journey down the track is drawn at track positions)."""
from __future__ import annotations

import numpy as np

from metro_ato.analysis.service_report import PUNCTUAL_S, ServiceRecording
from metro_ato.viz.figures import new_figure, save


def plot_service(rec: ServiceRecording, path: str, title: str = "") -> None:
    """OUT/line.png of a recorded service."""
    fig, (ax_t, ax_v) = new_figure(2, 4.0, sharex=False)
    length = rec.line_length_m
    journey = rec.journey
    down = {int(r[0]): bool(r[2]) for r in journey}

    def track(leg: int, s: np.ndarray) -> np.ndarray:
        return (length - s if down.get(leg) else s) / 1e3

    departures = {int(e["leg"]): e["time_s"] for e in rec.events
                  if e.get("event") == "departure"}
    for row in journey:
        leg = int(row[0])
        for t in (row[5], row[6]):
            ax_t.axvspan(t - PUNCTUAL_S, t + PUNCTUAL_S, color="0.85", lw=0)
        if leg > 0:   # the planned dwell before this leg
            y = track(leg, np.array([row[3]]))[0]
            ax_t.plot([journey[leg - 1][6], row[5]], [y, y], color="tab:blue", lw=1)
        plan = rec.planned.get(leg)
        if plan is not None:
            ax_t.plot(row[5] + plan[:, 5], track(leg, plan[:, 6]), color="tab:blue", lw=1,
                      label="planned (timetable)" if leg == 0 else None)
            ax_v.plot(track(leg, plan[:, 6]), plan[:, 7] * 3.6, color="tab:blue", lw=0.8,
                      label="planned" if leg == 0 else None)
    trace = np.array(rec.trace) if rec.trace else np.zeros((0, 4))
    for leg in np.unique(trace[:, 0]).astype(int):
        part = trace[trace[:, 0] == leg]
        if leg not in departures:
            continue
        t = departures[leg] + part[:, 1]
        ax_t.plot(t, track(leg, part[:, 2]), color="tab:red", lw=1, ls="--",
                  label="driven" if leg == 0 else None)
        ax_v.plot(track(leg, part[:, 2]), part[:, 3] * 3.6, color="tab:red", lw=0.8,
                  ls="--", label="driven" if leg == 0 else None)
    ax_t.plot([], [], color="0.85", lw=6, label=f"timetable +-{PUNCTUAL_S:g} s")
    ax_t.set_xlabel("service time [s]")
    ax_t.set_ylabel("track position [km]")
    ax_t.legend(loc="best", fontsize=8)
    ax_t.set_title(title or "line service")
    ax_v.set_xlabel("track position [km]")
    ax_v.set_ylabel("speed [km/h]")
    ax_v.legend(loc="best", fontsize=8)
    save(fig, path)
