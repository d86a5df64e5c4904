"""KPIs and plots of a recorded run, from the MCAP file alone (`scripts/report.py`)."""
from __future__ import annotations

from typing import Any

import numpy as np

from metro_ato.analysis.recorded_run import RecordedRun, load_recorded_run
from metro_ato.analysis.tracking import summarize_tracking, trailing_standstill
from metro_ato.control.base import ReferenceTable
from metro_ato.control.closed_loop import TrackingResult
from metro_ato.errors import MetroAtoError
from metro_ato.safety.limits import SpeedCurve


def tracking_result(run: RecordedRun) -> TrackingResult:
    """The Table 9 KPIs of a recorded trip, computed as the core closed loop computes them."""
    missing = [name for name, value in (("line", run.line), ("train", run.vehicle),
                                        ("profile", run.profile)) if value is None]
    if missing or len(run.states) < 2:
        what = ", ".join(missing) or "the train states"
        raise MetroAtoError(f"{run.path}: the recording has no {what}: nothing to report")
    dt = float(run.control_status.get("dt_s") or _step_of(run))
    trip = run.states[run.states[:, 0] >= 0]
    commands = run.commands[run.commands[:, 0] >= 0]
    n = min(len(trip) - 1, len(commands))
    states = np.column_stack([trip[: n + 1, i] for i in (1, 2, 3, 4, 5, 6)])
    arrived = any(s.get("state") == "arrived" for s in run.train_status)
    t_end = ReferenceTable.from_profile(run.profile, dt).end_time_s  # as the plant counts it
    still = trailing_standstill(states, dt, t_end) if arrived else 0
    limit = None
    if run.safety_limit is not None:
        limit = SpeedCurve(run.safety_limit[:, 0].copy(), run.safety_limit[:, 3].copy())
    status = commands[:n, 5]
    return summarize_tracking(
        run.control_status.get("controller", "recorded"), states, commands[:n, 2],
        run.profile, run.vehicle, run.line, dt, stopped=arrived, still=still, limit=limit,
        saturated=int(np.sum(status == 1)), invalid=int(np.sum(status == 2)),
        meta={"source": run.path})


def _step_of(run: RecordedRun) -> float:
    t = run.states[:, 1]
    steps = run.states[:, 0]
    if len(t) < 2:
        raise MetroAtoError(f"{run.path}: too few states to tell the step")
    return float((t[-1] - t[0]) / (steps[-1] - steps[0]))


def report(path: str) -> dict[str, Any]:
    run = load_recorded_run(path)
    result = tracking_result(run)
    return {"recording": path, "truncated": run.truncated, "warnings": run.warnings,
            "counts": run.counts, "plan": run.plan_status, **result.summary()}
