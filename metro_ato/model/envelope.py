"""Traction and braking force envelopes F_max(v) (paper Eq. 2 and 4).

Three forms, one protocol: piecewise polynomials in speed (the paper), a force limit with a
power limit (TTOBench trains), and a table of (speed, force) points. All take speeds in m/s
(scalars or arrays) and return forces in N; speeds above `max_speed_mps` get the value there.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from metro_ato.errors import require


class ForceEnvelope(Protocol):
    """Maximum force over speed."""

    @property
    def max_speed_mps(self) -> float: ...

    def force_n(self, speed_mps: ArrayLike) -> np.ndarray: ...


def _clip_speed(speed_mps: ArrayLike, max_speed_mps: float) -> np.ndarray:
    return np.clip(np.asarray(speed_mps, dtype=float), 0.0, max_speed_mps)


@dataclass(frozen=True)
class PiecewisePolynomialEnvelope:
    """F(v) = sum_k c_k v^k on [breakpoints[i], breakpoints[i+1]] (Eq. 2, 4).

    `coefficients[i]` are ascending powers, SI (N per (m/s)^k). A speed on a breakpoint takes
    the lower piece, as the paper's `0 <= v <= 51.5` does.
    """

    breakpoints_mps: tuple[float, ...]
    coefficients: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        bps = self.breakpoints_mps
        owner = type(self).__name__
        require(len(bps) >= 2 and bps[0] == 0.0, "breakpoints_mps", bps,
                "at least two speeds starting at 0", owner)
        require(all(b > a for a, b in zip(bps, bps[1:])), "breakpoints_mps", bps,
                "strictly increasing speeds", owner)
        require(len(self.coefficients) == len(bps) - 1, "coefficients", len(self.coefficients),
                f"one coefficient list per piece ({len(bps) - 1})", owner)
        require(all(len(c) >= 1 and all(math.isfinite(x) for x in c) for c in self.coefficients),
                "coefficients", self.coefficients, "non-empty lists of finite numbers", owner)

    @property
    def max_speed_mps(self) -> float:
        return self.breakpoints_mps[-1]

    def force_n(self, speed_mps: ArrayLike) -> np.ndarray:
        if isinstance(speed_mps, float):  # scalar fast path for step-by-step simulation
            v = min(max(speed_mps, 0.0), self.max_speed_mps)
            i = bisect.bisect_left(self.breakpoints_mps, v, 1, len(self.breakpoints_mps) - 1) - 1
            total = 0.0
            for c in reversed(self.coefficients[i]):
                total = total * v + c
            return total
        v = _clip_speed(speed_mps, self.max_speed_mps)
        piece = np.searchsorted(self.breakpoints_mps[1:-1], v, side="left")
        out = np.zeros_like(v)
        for i, coeffs in enumerate(self.coefficients):
            mask = piece == i
            if np.any(mask):
                out[mask] = np.polynomial.polynomial.polyval(v[mask], coeffs)
        return out


@dataclass(frozen=True)
class PowerLimitedEnvelope:
    """F(v) = min(F_max, P_max / v) + F_extra (TTOBench: motor force and power limits, plus a
    speed-independent part such as the pneumatic brake)."""

    max_force_n: float
    max_power_w: float
    top_speed_mps: float
    extra_force_n: float = 0.0

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name in ("max_force_n", "max_power_w", "top_speed_mps", "extra_force_n"):
            value = getattr(self, name)
            require(math.isfinite(value) and value >= 0.0, name, value, "a finite number >= 0",
                    owner)
        require(self.top_speed_mps > 0.0, "top_speed_mps", self.top_speed_mps, "> 0", owner)

    @property
    def max_speed_mps(self) -> float:
        return self.top_speed_mps

    def force_n(self, speed_mps: ArrayLike) -> np.ndarray:
        if isinstance(speed_mps, float):
            v = min(max(speed_mps, 0.0), self.top_speed_mps)
            limit = self.max_force_n if v <= 0.0 else min(self.max_force_n, self.max_power_w / v)
            return limit + self.extra_force_n
        v = _clip_speed(speed_mps, self.top_speed_mps)
        with np.errstate(divide="ignore"):
            power_limited = np.where(v > 0.0, self.max_power_w / np.maximum(v, 1e-12), np.inf)
        return np.minimum(self.max_force_n, power_limited) + self.extra_force_n


@dataclass(frozen=True)
class TabulatedEnvelope:
    """F(v) by linear interpolation in a table of (speed, force) points."""

    speeds_mps: tuple[float, ...]
    forces_n: tuple[float, ...]

    def __post_init__(self) -> None:
        owner = type(self).__name__
        s, f = self.speeds_mps, self.forces_n
        require(len(s) >= 2 and len(s) == len(f), "speeds_mps", s,
                "at least two points, as many speeds as forces", owner)
        require(s[0] == 0.0 and all(b > a for a, b in zip(s, s[1:])), "speeds_mps", s,
                "strictly increasing speeds starting at 0", owner)
        require(all(math.isfinite(x) and x >= 0.0 for x in f), "forces_n", f,
                "finite forces >= 0", owner)

    @property
    def max_speed_mps(self) -> float:
        return self.speeds_mps[-1]

    def force_n(self, speed_mps: ArrayLike) -> np.ndarray:
        v = _clip_speed(speed_mps, self.max_speed_mps)
        return np.interp(v, self.speeds_mps, self.forces_n)


def check_envelope(envelope: ForceEnvelope, top_speed_mps: float, name: str) -> str | None:
    """Return why `envelope` is unusable up to `top_speed_mps`, or None when it is fine."""
    if envelope.max_speed_mps + 1e-9 < top_speed_mps:
        return (f"{name} is defined up to {envelope.max_speed_mps * 3.6:.2f} km/h only, "
                f"below the top speed {top_speed_mps * 3.6:.2f} km/h")
    probe = np.linspace(0.0, top_speed_mps, 2001)
    force = envelope.force_n(probe)
    if not np.all(np.isfinite(force)):
        return f"{name} is not finite everywhere in [0, {top_speed_mps * 3.6:.2f}] km/h"
    if np.min(force) < 0.0:
        worst = float(probe[np.argmin(force)])
        return (f"{name} is negative ({float(np.min(force)) / 1e3:.3f} kN) at "
                f"{worst * 3.6:.2f} km/h")
    return None
