"""Delay compensation by a predictor of the commands in flight (a Smith-type predictor).

The actuator of Eq. 28 is a transport delay T_d and a lag tau. The controller keeps two
branches of its own commands: an undelayed one (the lag alone) and a delayed one (the lag of
the commands T_d late). Their difference is the speed and distance the commands already
issued will still add over the next T_d, so the controller acts on the predicted state at
t + T_d and the loop behaves like an undelayed one:

    v(t+T_d) ~ v + (V_lag - V_delayed) + d_hat T_d
    s(t+T_d) ~ s + v T_d + (S_lag - S_delayed - V_delayed T_d) + d_hat T_d^2 / 2

The delayed branch is, by default, the commands themselves T_d late (a `DelayLine`, as the
disturbance observer keeps them): the prediction is then exact for the nominal model. With
`exact=False` it is the paper's first-order Pade model (Eq. 32-34),
exp(-T_d s) ~ (1 - s/lambda)/(1 + s/lambda), lambda = 2/T_d, which turns Eq. 28 into

    a_c + q2 da_c/dt + q1 d2a_c/dt2 = a_t - q3 da_t/dt,
    q1 = tau/lambda, q2 = (lambda tau + 1)/lambda, q3 = 1/lambda,

integrated through the identity (1 - s/l)/(1 + s/l) = -1 + 2/(1 + s/l): one first-order state,
discretised so that its low-frequency delay is exactly T_d. The Pade branch is only right for
slow commands: after a step of the command it errs by a transient of hundredths of a m/s,
which the feedback then corrects as if it were a tracking error. The paper puts q1..q3 into
the control law, which would invert the non-minimum-phase zero at s = +lambda (an unstable
inverse: docs/CONTROL.md). The lag is exact (ZOH) in both branches.
"""
from __future__ import annotations

from mypy_extensions import mypyc_attr

from metro_ato.plant.actuator import DelayLine, lag_factor


def pade_coefficients(delay_s: float, lag_s: float) -> tuple[float, float, float]:
    """(q1, q2, q3) of Eq. 34 for T_d > 0."""
    lam = 2.0 / delay_s
    return lag_s / lam, (lam * lag_s + 1.0) / lam, 1.0 / lam


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class DelayPredictor:
    """State of the commands in flight through delay T_d and lag tau (nominal values).

    States: the lag output z (undelayed branch), the delayed commands (a `DelayLine`) or the
    Pade pole y, the lag output z_d of the delayed branch, and two running differences,
    D_v = V_lag - V_delayed and P = S_lag - S_delayed - V_delayed T_d, which stay bounded (no
    growing integrals).
    """

    __slots__ = ("delay_s", "dt_s", "_a_lag", "_a_pade_pole", "_pade", "_z", "_y", "_zd",
                 "_dv", "_p", "_c", "_line")

    def __init__(self, delay_s: float, lag_s: float, dt_s: float,
                 exact: bool = True) -> None:
        self.delay_s, self.dt_s = delay_s, dt_s
        self._line = DelayLine(delay_s, dt_s) if exact and delay_s > 0 else None
        self._a_lag = lag_factor(lag_s, dt_s)
        # Discrete pole whose branch delays slow inputs by exactly T_d (ZOH would give T_d - dt).
        self._a_pade_pole = 1.0 if delay_s <= 0 else 1.0 / (1.0 + 0.5 * delay_s / dt_s)
        self._pade = delay_s > 0
        # dt, dt^2/2, dt T_d, T_d, T_d^2/2
        self._c = (dt_s, 0.5 * dt_s * dt_s, dt_s * delay_s, delay_s, 0.5 * delay_s * delay_s)
        self.reset()

    def reset(self) -> None:
        self._z = self._y = self._zd = self._dv = self._p = 0.0
        if self._line is not None:
            self._line.reset(0.0)

    @property
    def actuator_ahead_mps2(self) -> float:
        """The model's a_c at t + T_d (the lag output of the commands issued so far)."""
        return self._z

    def update(self, u: float) -> None:
        """Advance one step with the command `u` issued now."""
        dt, half_dt2, dt_t, _, _ = self._c
        a_lag = self._a_lag
        z = self._z + a_lag * (u - self._z)
        line = self._line
        if line is not None:
            w = line.push(u)
        elif self._pade:
            y = self._y + self._a_pade_pole * (u - self._y)
            self._y = y
            w = 2.0 * y - u
        else:
            w = u
        zd = self._zd + a_lag * (w - self._zd)
        self._z, self._zd = z, zd
        # Both branches integrated as the plant integrates (the new a_c held over the step):
        # S += V dt + a dt^2/2, V += a dt, for the difference of the branches.
        e = z - zd
        self._p = self._p + self._dv * dt + half_dt2 * e - dt_t * zd
        self._dv = self._dv + e * dt

    def predict(self, s_m: float, v_mps: float, d_hat_mps2: float,
                d_position_mps2: float | None = None) -> tuple[float, float]:
        """(s, v) expected at t + T_d from the measured (s, v) and a disturbance estimate:
        `d_hat_mps2` its mean over the horizon, `d_position_mps2` its mean weighted by the
        time left, 2 (T_d - t) / T_d^2, which is what moves the position (default: the
        mean, right for a disturbance constant over the horizon)."""
        _, _, _, T, half_t2 = self._c
        d_s = d_hat_mps2 if d_position_mps2 is None else d_position_mps2
        return (s_m + v_mps * T + self._p + half_t2 * d_s,
                v_mps + self._dv + d_hat_mps2 * T)

    def advance(self, u: float, s_m: float, v_mps: float, d_hat_mps2: float,
                d_position_mps2: float | None = None) -> tuple[float, float]:
        """update(u) then predict(s, v, d_hat, d_position): the controller's step."""
        self.update(u)
        return self.predict(s_m, v_mps, d_hat_mps2, d_position_mps2)
