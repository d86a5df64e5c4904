"""Disturbance observer (paper Sec. 5.3, Eq. 53-57, Fig. 13).

The nominal actuator G_n(s) = exp(-T_n s)/(tau_n s + 1) (Eq. 54) turns the commands into the
expected control acceleration a_n; the disturbance is what the measured motion does beyond
it, d = dv/dt - a_n (Eq. 31), seen through a low-pass Q(s):

    d_hat = Q(s) [s v - G_n(s) u]                          (Eq. 55-56)

Q(s) = 1/(T_q s + 1)^2 (the paper leaves Q open; "Q(s) = 1" in Eq. 57 is the ideal case):
second order so that speed noise is not differentiated into the estimate. With G_n = G the
estimate is exact up to the filter lag; a model error biases it as Eq. 57 says. The delay of
G_n is an exact delay line here (the observer has the command history). At standstill the
train is held by its brake, so nothing is learnt there: the estimate is frozen.

With the line known (the controller's nominal tables), the known line and Davis resistance
at the measured state joins the model (`update(..., known_mps2)`): the observer then
estimates only what the nominal model misses, and the controller feeds the known resistance
forward at the *predicted* position, so a gradient change is met when the command acts
instead of a filter lag plus T_d after it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from mypy_extensions import mypyc_attr

from metro_ato.control.base import check_actuator, check_gain
from metro_ato.plant.actuator import DelayLine, lag_factor


@mypyc_attr(native_class=False)  # a plain Python class: pickles, copies
@dataclass(frozen=True)
class DisturbanceObserverParams:
    """Nominal delay and lag of the observer's inverse model, its Q-filter (Sec. 5.3)."""
    delay_s: float = 0.5        # T_n
    lag_s: float = 0.1          # tau_n
    filter_s: float = 0.4       # T_q of Q(s)
    dt_s: float = 0.01
    standstill_mps: float = 0.05

    def __post_init__(self) -> None:
        owner = "DisturbanceObserverParams"
        check_actuator(owner, self.delay_s, self.lag_s, self.dt_s)
        check_gain(owner, "filter_s", self.filter_s, strict=True)
        check_gain(owner, "standstill_mps", self.standstill_mps)


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class DisturbanceObserver:
    """`update(u_applied, v_measured) -> d_hat` once per step, after the command is known."""

    __slots__ = ("params", "_delay", "_a_lag", "_a_q", "_an", "_vf", "_af", "_d1", "_d",
                 "_started", "_gain", "_rest", "_still")

    def __init__(self, params: DisturbanceObserverParams = DisturbanceObserverParams()) -> None:
        self.params = params
        self._delay = DelayLine(params.delay_s, params.dt_s)
        self._a_lag = lag_factor(params.lag_s, params.dt_s)
        self._a_q = 1.0 - math.exp(-params.dt_s / params.filter_s)
        self._gain = self._a_q / params.dt_s       # Q(s) s on samples
        self._rest = params.dt_s / self._a_q
        self._still = params.standstill_mps
        self.reset()

    def reset(self) -> None:
        self._delay.reset(0.0)
        self._an = self._vf = self._af = self._d1 = self._d = 0.0
        self._started = False

    @property
    def estimate_mps2(self) -> float:
        return self._d

    def update(self, u_mps2: float, v_mps: float, known_mps2: float = 0.0) -> float:
        """Feed the command applied over the last step and the speed measured now;
        `known_mps2` is the part of the disturbance the nominal model already knows (the line
        resistance at the measured state): the estimate is then of what it misses."""
        # a_n: the command through the nominal delay and lag (what acts on the train now).
        delayed = self._delay.push(u_mps2)
        an = self._an + self._a_lag * (delayed - self._an)
        self._an = an
        aq = self._a_q
        if v_mps <= self._still or not self._started:
            # Held (or just started): restart the filters as if the train followed a_n.
            self._af = an + known_mps2
            self._vf = v_mps - (an + known_mps2) * self._rest
            self._started = True
            return self._d
        # Q(s) s v and Q(s) a_n from the filter states before their update (exact for ramps).
        vf, af = self._vf, self._af
        d1 = (v_mps - vf) * self._gain - af
        self._vf = vf + aq * (v_mps - vf)
        self._af = af + aq * (an + known_mps2 - af)
        self._d1 = d1
        d = self._d + aq * (d1 - self._d)
        self._d = d
        return d
