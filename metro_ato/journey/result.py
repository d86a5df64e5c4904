"""A planned journey: its legs as planned, the whole-journey profile, the passing points."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from metro_ato.journey.allocation import Allocation, Boundary, InnerPoint
from metro_ato.journey.curves import CurvePoint, SectionCurve
from metro_ato.journey.legs import Leg, passing_time_s
from metro_ato.journey.model import Journey, TimingPoint
from metro_ato.planning import PlanningProblem
from metro_ato.profile import SpeedProfile
from metro_ato.journey.settings import CurveSettings
from metro_ato.sim.modes import Mode


@dataclass(frozen=True, eq=False)
class LegPlan:
    """One leg as planned: allocated time, the plan at it, and its times in the journey.
    `lower_bound_j` is certified for every profile that meets the allocated time."""

    leg: Leg
    min_time_s: float
    allocated_time_s: float
    point: CurvePoint
    departure_s: float
    lower_bound_j: float = math.nan

    @property
    def from_stop(self) -> str:
        return self.leg.from_name

    @property
    def to_stop(self) -> str:
        return self.leg.to_name

    @property
    def start_m(self) -> float:
        return self.leg.start_m

    @property
    def length_m(self) -> float:
        return self.leg.length_m

    @property
    def running_time_s(self) -> float:
        return self.point.running_time_s

    @property
    def arrival_s(self) -> float:
        return self.departure_s + self.running_time_s

    @property
    def energy_j(self) -> float:
        """The leg's energy of the planning objective (traction work, or net electrical)."""
        return self.point.energy_j

    @property
    def profile(self) -> SpeedProfile:
        return self.point.plan.profile


@dataclass(frozen=True, eq=False)
class JourneyPlan:
    """A planned journey: the curves per leg, the allocation and the legs' profiles."""
    journey: Journey
    template: PlanningProblem
    settings: CurveSettings
    curves: tuple[SectionCurve, ...]       # per leg
    boundaries: tuple[Boundary, ...]
    inner: tuple[InnerPoint, ...]
    allocation: Allocation
    legs: tuple[LegPlan, ...]
    split: tuple[int, ...] = ()            # passing points the journey is split at
    notes: tuple[str, ...] = ()

    @property
    def energy_j(self) -> float:
        return float(sum(leg.energy_j for leg in self.legs))

    @property
    def lower_bound_j(self) -> float:
        return float(sum(leg.lower_bound_j for leg in self.legs))

    @property
    def journey_time_s(self) -> float:
        return self.legs[-1].arrival_s - self.legs[0].departure_s

    def leg_of(self, position_m: float) -> int:
        """Index of the leg that contains `position_m` (a leg's start belongs to it)."""
        for i, leg in enumerate(self.legs):
            if position_m < leg.leg.end_m:
                return i
        return len(self.legs) - 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The whole journey's profile: t_s, s_m (along journey.line), v_mps, a_mps2, mode;
        a dwell is two samples at the stop in mode HOLD."""
        return stitch(self.legs)


def stitch(legs: Sequence[LegPlan]) -> dict[str, np.ndarray]:
    """The legs' profiles as one journey profile on the journey's clock (dwells included)."""
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("t_s", "s_m", "v_mps", "a_mps2",
                                                           "mode")}
    for i, leg in enumerate(legs):
        p = leg.profile
        t = p.t_s - p.t_s[0] + leg.departure_s
        mode = p.mode.astype(np.int8).copy()
        if i + 1 < len(legs) and leg.leg.end_speed_mps == 0.0:
            mode[-1] = Mode.HOLD
        cut = slice(None)
        if parts["t_s"] and t[0] <= parts["t_s"][-1][-1] + 1e-9:   # no dwell: one sample
            cut = slice(1, None)
        parts["t_s"].append(t[cut])
        parts["s_m"].append(p.s_m[cut] + leg.start_m)
        parts["v_mps"].append(p.v_mps[cut])
        parts["a_mps2"].append(p.a_mps2[cut])
        parts["mode"].append(mode[cut])
    return {k: np.concatenate(v) for k, v in parts.items()}


def passing_report(plan: JourneyPlan) -> list[dict[str, Any]]:
    """Time and speed at every passing point as planned, against its window and bounds."""
    out = []
    for point in plan.journey.passing_points:
        leg = plan.legs[plan.leg_of(point.position_m)]
        local = point.position_m - leg.start_m
        t = leg.departure_s + passing_time_s(leg.point, local)
        v = float(np.interp(local, leg.profile.s_m, leg.profile.v_mps))
        out.append({"position_m": point.position_m, "time_s": t, "speed_mps": v,
                    "meets": meets(point, t, v)})
    return out


def meets(point: TimingPoint, t: float, v: float, tol_s: float = 0.5,
          tol_mps: float = 0.05) -> bool:
    """True when time `t` and speed `v` at the point are within its window and bounds."""
    return ((point.earliest_s is None or t >= point.earliest_s - tol_s)
            and (point.latest_s is None or t <= point.latest_s + tol_s)
            and (point.min_speed_mps is None or v >= point.min_speed_mps - tol_mps)
            and (point.max_speed_mps is None or v <= point.max_speed_mps + tol_mps))
