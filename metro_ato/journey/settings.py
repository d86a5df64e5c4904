"""How a journey's curves are sampled, its legs planned and its plans certified."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from metro_ato.errors import ParameterError

# Curve sample times T_min (1 + spread x supplement); the exact method sweeps their span.
CURVE_SPREAD = (0.4, 0.8, 1.25, 2.0)
MIN_SUPPLEMENT = 0.02     # the supplement the samples are spread over is at least this
REPLAN_TOL_S = 0.05       # a leg is re-planned when its allocated time moves more than this
ADAPTIVE_MIN_SPAN_S = 4.0  # hull segments shorter than this get no adaptive sample
PASSING_SOLVES = 3         # plans of a leg that runs short into a passing point
# Options of the exact method, without the certified bound (computed separately at the
# allocated times, `certify`). A curve only needs points of the curve: its samples are the DP
# paths of one multiplier sweep over the sample times' span, each at its own running time, not
# polished (curves.plan_points; BENCHMARKS.md, line section, compares polished samples and
# other batches); a leg is planned and polished at its allocated time unless a curve point
# runs exactly that long.
PLAN_OPTIONS: dict[str, Any] = {"certify": False}
CURVE_OPTIONS: dict[str, Any] = {**PLAN_OPTIONS, "polish_path": False}


@dataclass(frozen=True)
class CurveSettings:
    """How curves are sampled, legs planned and plans certified. `fractions` None: the
    samples spread over the journey's own supplement (CURVE_SPREAD)."""

    method: str = "optimal"
    fractions: tuple[float, ...] | None = None
    plan_options: dict[str, Any] = field(default_factory=lambda: dict(PLAN_OPTIONS))
    curve_options: dict[str, Any] = field(default_factory=lambda: dict(CURVE_OPTIONS))
    refine_rounds: int = 2
    adaptive_rounds: int = 1
    certify: bool = True
    split_passing: bool = True
    seed: int = 1

    def __post_init__(self) -> None:
        if self.fractions is not None and (
                not self.fractions or any(not (0.0 < f <= 3.0) for f in self.fractions)):
            raise ParameterError("fractions", self.fractions, "supplements in (0, 3]",
                                 "CurveSettings")
        for name in ("refine_rounds", "adaptive_rounds"):
            if getattr(self, name) < 0:
                raise ParameterError(name, getattr(self, name), "an integer >= 0",
                                     "CurveSettings")

    def options(self, curve: bool = False) -> dict[str, Any]:
        """Planner options of a curve sample or of a leg's plan (exact method only)."""
        if self.method != "optimal":
            return {}
        return dict(self.curve_options if curve else self.plan_options)

    def rng(self, leg: int, salt: int = 0) -> np.random.Generator | None:
        if self.method == "optimal":
            return None
        return np.random.default_rng([self.seed, leg, salt])

    def sample_fractions(self, supplement: float) -> tuple[float, ...]:
        if self.fractions is not None:
            return self.fractions
        return tuple(max(supplement, MIN_SUPPLEMENT) * f for f in CURVE_SPREAD)
