"""A speed profile over time: what a planner produces and a controller tracks.

Arrays of equal length, sampled in time: t_s increasing, s_m non-decreasing, v_mps >= 0;
a_mps2[j] and mode[j] hold on [t_j, t_{j+1}). Look-ups interpolate linearly.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np
from numpy.typing import ArrayLike

from metro_ato.errors import ParameterError
from metro_ato.sim.modes import Run

if TYPE_CHECKING:
    from metro_ato.model.line import Line

PROFILE_FIELDS = ("t_s", "s_m", "v_mps", "a_mps2", "mode")
POSITION_TOLERANCE_M = 0.5   # how far a profile's ends may lie from its interval's stations


@dataclass(frozen=True, eq=False)
class SpeedProfile:
    """A speed profile over time and distance: what a planner produces and a controller tracks."""
    t_s: np.ndarray
    s_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    mode: np.ndarray
    meta: Mapping[str, Any] = field(default_factory=dict)  # method, trip time, ...

    def __post_init__(self) -> None:
        n = len(self.t_s)
        owner = "SpeedProfile"
        if n < 2:
            raise ParameterError("t_s", n, "at least two samples", owner)
        for name in PROFILE_FIELDS:
            arr = getattr(self, name)
            if len(arr) != n:
                raise ParameterError(name, f"{len(arr)} samples", f"{n} samples like t_s", owner)
            if not np.all(np.isfinite(arr)):
                raise ParameterError(name, "non-finite values", "finite numbers", owner)
        if np.any(np.diff(self.t_s) <= 0):
            raise ParameterError("t_s", "not increasing", "strictly increasing times", owner)
        if np.any(np.diff(self.s_m) < -1e-9):
            raise ParameterError("s_m", "decreasing", "non-decreasing positions", owner)
        if np.any(self.v_mps < -1e-9):
            raise ParameterError("v_mps", float(self.v_mps.min()), "speeds >= 0", owner)

    @classmethod
    def from_run(cls, run: Run, **meta: Any) -> "SpeedProfile":
        return cls(run.t_s.copy(), run.s_m.copy(), run.v_mps.copy(), run.a_mps2.copy(),
                   run.mode.astype(np.int8), dict(meta))

    @classmethod
    def from_arrays(cls, data: Mapping[str, ArrayLike], **meta: Any) -> "SpeedProfile":
        missing = [k for k in PROFILE_FIELDS if k not in data]
        if missing:
            raise ParameterError("profile", f"missing {', '.join(missing)}",
                                 "arrays " + ", ".join(PROFILE_FIELDS), "SpeedProfile")
        arrays = {}
        for k in PROFILE_FIELDS:
            try:
                arrays[k] = np.asarray(data[k], dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(k, "<not numeric>", "a list of numbers",
                                     "SpeedProfile") from None
            if arrays[k].ndim != 1:
                raise ParameterError(k, f"shape {arrays[k].shape}", "a flat list", "SpeedProfile")
        arrays["mode"] = arrays["mode"].astype(np.int8)
        return cls(**arrays, meta=dict(meta))

    def digest(self) -> str:
        """A short hash of the samples: two nodes that decoded one profile agree on it."""
        h = hashlib.blake2b(digest_size=8)
        for name in PROFILE_FIELDS:
            h.update(np.ascontiguousarray(getattr(self, name), dtype=float).tobytes())
        return h.hexdigest()

    def as_dict(self) -> dict[str, list[float]]:
        return {k: getattr(self, k).tolist() for k in PROFILE_FIELDS}

    @property
    def running_time_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1] - self.s_m[0])

    def at_time(self, t_s: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, v, a) at times `t_s`; before the start the first sample, after the end the last
        position at standstill."""
        t = np.asarray(t_s, dtype=float)
        s = np.interp(t, self.t_s, self.s_m)
        v = np.interp(t, self.t_s, self.v_mps)
        k = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, len(self.t_s) - 1)
        a = np.where(t >= self.t_s[-1], 0.0, self.a_mps2[k])
        return s, v, a

    def speed_at_position(self, s_m: ArrayLike) -> np.ndarray:
        """v(s) by interpolation over position (for position-based tracking)."""
        s_unique, idx = np.unique(self.s_m, return_index=True)
        return np.interp(np.asarray(s_m, dtype=float), s_unique, self.v_mps[idx])


def profile_mismatch(profile: SpeedProfile, line: Line) -> str | None:
    """None when `profile` belongs to the line data at hand: it runs from the line's first to
    its last station and ends at rest; else what is wrong, for a log line or a status message.
    Checked before a departure and before a controller tracks it: a profile planned for
    another interval (stale after the line data changed, or simply wrong) drives no train."""
    start_m, stop_m = line.stations[0].position_m, line.stations[-1].position_m
    s0, s1 = float(profile.s_m[0]), float(profile.s_m[-1])
    if abs(s0 - start_m) > POSITION_TOLERANCE_M or abs(s1 - stop_m) > POSITION_TOLERANCE_M:
        return (f"the profile runs from {s0:.1f} m to {s1:.1f} m, the line's interval from "
                f"{start_m:.1f} m to {stop_m:.1f} m (allowed: within "
                f"{POSITION_TOLERANCE_M:g} m)")
    if float(profile.v_mps[-1]) > 0.2:
        return f"the profile ends at {float(profile.v_mps[-1]):.2f} m/s, not at rest"
    return None
