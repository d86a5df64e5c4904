"""Actuator dynamics of Eq. 28, da_c/dt = -(1/tau) a_c + (1/tau) a_t(t - T_d), as two pieces:
a transport delay (a ring buffer) and a first-order lag (exact zero-order-hold update).

Both run in plain Python floats: they sit in a loop that must cost microseconds per step.
"""
from __future__ import annotations

import math
from collections import deque

from mypy_extensions import mypyc_attr

from metro_ato.errors import require


def lag_factor(tau_s: float, dt_s: float) -> float:
    """alpha of the exact ZOH update a_c += alpha (u - a_c) of a first-order lag; 1 for tau = 0."""
    return 1.0 if tau_s <= 0.0 else 1.0 - math.exp(-dt_s / tau_s)


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class DelayLine:
    """y(t) = u(t - T_d) on a fixed step, with linear interpolation for fractional delays.

    `push(u)` stores the input of the current step and returns the delayed one; before the
    delay has elapsed the initial value comes out. The history is a deque of the last n + 2
    inputs (n = whole steps of delay): after appending u, `_buf[1]` is the input n steps
    ago and `_buf[0]` the one before (both O(1) at the deque's left end); `reset` refills
    the same deque, so a caller may keep a reference to it.
    """

    __slots__ = ("delay_s", "dt_s", "_n", "_frac", "_buf", "_size", "initial")

    def __init__(self, delay_s: float, dt_s: float, initial: float = 0.0) -> None:
        require(math.isfinite(delay_s) and delay_s >= 0.0, "delay_s", delay_s,
                "a finite delay >= 0 s", "DelayLine")
        require(math.isfinite(dt_s) and dt_s > 0.0, "dt_s", dt_s, "a step > 0 s", "DelayLine")
        self.delay_s, self.dt_s, self.initial = delay_s, dt_s, initial
        steps = delay_s / dt_s
        self._n = int(math.floor(steps + 1e-9))
        self._frac = max(steps - self._n, 0.0) if steps - self._n > 1e-9 else 0.0
        self._size = self._n + 2
        self._buf: deque[float] = deque(maxlen=self._size)
        self.reset(initial)

    def reset(self, initial: float = 0.0) -> None:
        self.initial = initial
        self._buf.clear()
        self._buf.extend([initial] * self._size)

    def push(self, u: float) -> float:
        buf = self._buf
        buf.append(u)
        out = buf[1]  # the input n steps ago
        if self._frac:
            out += self._frac * (buf[0] - out)
        return out
