"""KPIs and plots of a recorded run, from the MCAP file alone (`scripts/report.py`)."""
from __future__ import annotations

from typing import Any

import numpy as np

from metro_ato.analysis.recorded_run import RecordedRun, load_recorded_run
from metro_ato.control.supervision import CODE_GUARDED
from metro_ato.control.tracking_result import (
    TrackingResult,
    summarize_tracking,
    trailing_standstill,
)
from metro_ato.errors import MetroAtoError
from metro_ato.safety.limits import SpeedCurve


def tracking_result(run: RecordedRun) -> TrackingResult:
    """The Table 9 KPIs of a recorded trip, computed as the core closed loop computes them."""
    missing = [name for name, value in (("line", run.line), ("train", run.vehicle),
                                        ("profile", run.profile)) if value is None]
    if missing or len(run.states) < 2:
        what = ", ".join(missing) or "the train states"
        raise MetroAtoError(f"{run.path}: the recording has no {what}: nothing to report")
    profile, vehicle, line = run.profile, run.vehicle, run.line
    assert profile is not None and vehicle is not None and line is not None  # checked above
    dt = float(run.control_status.get("dt_s") or _step_of(run))
    trip = run.states[run.states[:, 0] >= 0]
    gaps = np.nonzero(np.diff(trip[:, 0]) != 1.0)[0]
    if len(trip) < 2 or trip[0, 0] != 0.0 or len(gaps):
        where = f"after step {trip[gaps[0], 0]:.0f}" if len(gaps) else "at the departure"
        raise MetroAtoError(f"{run.path}: the recorded train states are not one step after "
                            f"the other ({where}): no KPIs from an incomplete series")
    n = len(trip) - 1
    commands = commands_by_step(run.commands, n)
    states = np.column_stack([trip[:, i] for i in (1, 2, 3, 4, 5, 6)])
    arrived = any(s.get("state") == "arrived" for s in run.train_status)
    still = trailing_standstill(states) if arrived else 0
    limit = None
    if run.safety_limit is not None:
        limit = SpeedCurve(run.safety_limit[:, 0].copy(), run.safety_limit[:, 3].copy())
    status = commands[:, 5]
    return summarize_tracking(
        run.control_status.get("controller", "recorded"), states, commands[:, 2],
        profile, vehicle, line, dt, stopped=arrived, still=still, limit=limit,
        saturated=int(np.sum(status == 1)), invalid=int(np.sum(status == 2)),
        meta={"source": run.path,
              "steps_without_command": int(np.sum(np.isnan(commands[:, 0]))),
              "guarded_steps": int(np.sum(status == CODE_GUARDED))})


def commands_by_step(commands: np.ndarray, steps: int) -> np.ndarray:
    """The recorded command rows of trip steps 0..steps-1, one row per step: the last one
    recorded for that step, NaN where none was (the controller was silent or dead and the
    plant drove on its watchdog; commands of the departure lead, t < 0, are left out)."""
    out = np.full((steps, commands.shape[1]), np.nan)
    if len(commands):
        step = commands[:, 0].astype(np.int64)
        ok = np.nonzero((step >= 0) & (step < steps))[0]
        # np.unique on the reversed rows finds the last row of each step.
        last, where = np.unique(step[ok][::-1], return_index=True)
        out[last] = commands[ok[::-1][where]]
    return out


def _step_of(run: RecordedRun) -> float:
    t = run.states[:, 1]
    steps = run.states[:, 0]
    if len(t) < 2:
        raise MetroAtoError(f"{run.path}: too few states to tell the step")
    return float((t[-1] - t[0]) / (steps[-1] - steps[0]))


def report(path: str) -> dict[str, Any]:
    """The KPIs and counts of a recording, as `scripts/report.py` prints them."""
    run = load_recorded_run(path)
    result = tracking_result(run)
    return {"recording": path, "truncated": run.truncated, "warnings": run.warnings,
            "counts": run.counts, "plan": run.plan_status,
            "steps_without_command": result.meta["steps_without_command"], **result.summary()}
