"""Actuator dynamics of Eq. 28, da_c/dt = -(1/tau) a_c + (1/tau) a_t(t - T_d), as two pieces:
a transport delay (a ring buffer) and a first-order lag (exact zero-order-hold update).

Both run in plain Python floats: they sit in a loop that must cost microseconds per step.
"""
from __future__ import annotations

import math

from metro_ato.errors import require


def lag_factor(tau_s: float, dt_s: float) -> float:
    """alpha of the exact ZOH update a_c += alpha (u - a_c) of a first-order lag; 1 for tau = 0."""
    return 1.0 if tau_s <= 0.0 else 1.0 - math.exp(-dt_s / tau_s)


class DelayLine:
    """y(t) = u(t - T_d) on a fixed step, with linear interpolation for fractional delays.

    `push(u)` stores the input of the current step and returns the delayed one; before the
    delay has elapsed the initial value comes out.
    """

    __slots__ = ("delay_s", "dt_s", "_n", "_frac", "_buf", "_i", "_size", "initial")

    def __init__(self, delay_s: float, dt_s: float, initial: float = 0.0) -> None:
        require(math.isfinite(delay_s) and delay_s >= 0.0, "delay_s", delay_s,
                "a finite delay >= 0 s", "DelayLine")
        require(math.isfinite(dt_s) and dt_s > 0.0, "dt_s", dt_s, "a step > 0 s", "DelayLine")
        self.delay_s, self.dt_s, self.initial = delay_s, dt_s, initial
        steps = delay_s / dt_s
        self._n = int(math.floor(steps + 1e-9))
        self._frac = max(steps - self._n, 0.0) if steps - self._n > 1e-9 else 0.0
        self._size = self._n + 2
        self.reset(initial)

    def reset(self, initial: float = 0.0) -> None:
        self.initial = initial
        self._buf = [initial] * self._size
        self._i = 0

    def push(self, u: float) -> float:
        buf, size = self._buf, self._size
        i = self._i
        buf[i] = u
        j = i - self._n
        if j < 0:
            j += size
        out = buf[j]
        if self._frac:
            k = j - 1 if j > 0 else size - 1
            out += self._frac * (buf[k] - out)
        self._i = i + 1 if i + 1 < size else 0
        return out
