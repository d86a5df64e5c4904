"""Delay compensation by a Pade-model predictor (paper Eq. 32-34).

The first-order Pade approximation exp(-T_d s) ~ (1 - s/lambda)/(1 + s/lambda), lambda = 2/T_d
(Eq. 32), turns Eq. 28 into the ODE of Eq. 33-34,

    a_c + q2 da_c/dt + q1 d2a_c/dt2 = a_t - q3 da_t/dt,
    q1 = tau/lambda, q2 = (lambda tau + 1)/lambda, q3 = 1/lambda.

The paper puts q1..q3 into the control law, which would invert the non-minimum-phase zero
at s = +lambda (an unstable inverse: see docs/CONTROL.md). Here the same ODE is integrated
inside the controller as the *delayed branch* of a predictor, next to an undelayed branch
(lag only). Their difference is the speed and distance the commands already issued will
still add over the next T_d, so the controller acts on the predicted state at t + T_d and
the loop behaves like an undelayed one (a Smith-type predictor built on Eq. 34):

    v(t+T_d) ~ v + (V_lag - V_pade) + d_hat T_d
    s(t+T_d) ~ s + v T_d + (S_lag - S_pade - V_pade T_d) + d_hat T_d^2 / 2

The Pade branch uses the identity (1 - s/l)/(1 + s/l) = -1 + 2/(1 + s/l): one first-order
state, discretised so that its low-frequency delay is exactly T_d; the lag is exact (ZOH).
"""
from __future__ import annotations

from metro_ato.plant.actuator import lag_factor


def pade_coefficients(delay_s: float, lag_s: float) -> tuple[float, float, float]:
    """(q1, q2, q3) of Eq. 34 for T_d > 0."""
    lam = 2.0 / delay_s
    return lag_s / lam, (lam * lag_s + 1.0) / lam, 1.0 / lam


class PadePredictor:
    """State of the commands in flight through delay T_d and lag tau (nominal values)."""

    __slots__ = ("delay_s", "dt_s", "_a_lag", "_a_pade_pole", "_z", "_y", "_zd", "_vn",
                 "_vd", "_sn", "_sd")

    def __init__(self, delay_s: float, lag_s: float, dt_s: float) -> None:
        self.delay_s, self.dt_s = delay_s, dt_s
        self._a_lag = lag_factor(lag_s, dt_s)
        # Discrete pole whose branch delays slow inputs by exactly T_d (ZOH would give T_d - dt).
        self._a_pade_pole = 1.0 if delay_s <= 0 else 1.0 / (1.0 + 0.5 * delay_s / dt_s)
        self.reset()

    def reset(self) -> None:
        self._z = self._y = self._zd = 0.0
        self._vn = self._vd = self._sn = self._sd = 0.0

    @property
    def actuator_ahead_mps2(self) -> float:
        """The model's a_c at t + T_d (the lag output of the commands issued so far)."""
        return self._z

    def update(self, u: float) -> None:
        """Advance one step with the command `u` issued now."""
        dt = self.dt_s
        a_lag = self._a_lag
        z = self._z + a_lag * (u - self._z)
        y = self._y + self._a_pade_pole * (u - self._y)
        w = 2.0 * y - u if self.delay_s > 0 else u
        zd = self._zd + a_lag * (w - self._zd)
        self._z, self._y, self._zd = z, y, zd
        # Integrals of both branches as the plant integrates (the new a_c held over the step).
        vn, vd = self._vn, self._vd
        self._sn += (vn + 0.5 * z * dt) * dt
        self._sd += (vd + 0.5 * zd * dt) * dt
        self._vn = vn + z * dt
        self._vd = vd + zd * dt

    def advance(self, u: float, s_m: float, v_mps: float,
                d_hat_mps2: float) -> tuple[float, float]:
        """update(u) then predict(s, v, d_hat) in one call (the controller's step)."""
        dt = self.dt_s
        a_lag = self._a_lag
        z = self._z + a_lag * (u - self._z)
        y = self._y + self._a_pade_pole * (u - self._y)
        w = 2.0 * y - u if self.delay_s > 0 else u
        zd = self._zd + a_lag * (w - self._zd)
        self._z, self._y, self._zd = z, y, zd
        vn, vd = self._vn, self._vd
        sn = self._sn + (vn + 0.5 * z * dt) * dt
        sd = self._sd + (vd + 0.5 * zd * dt) * dt
        vn += z * dt
        vd += zd * dt
        self._sn, self._sd, self._vn, self._vd = sn, sd, vn, vd
        T = self.delay_s
        return (s_m + v_mps * T + (sn - sd - vd * T) + 0.5 * d_hat_mps2 * T * T,
                v_mps + (vn - vd) + d_hat_mps2 * T)

    def predict(self, s_m: float, v_mps: float, d_hat_mps2: float) -> tuple[float, float]:
        """(s, v) expected at t + T_d from the measured (s, v) and a disturbance estimate."""
        T = self.delay_s
        vd = self._vd
        v_pred = v_mps + (self._vn - vd) + d_hat_mps2 * T
        s_pred = s_m + v_mps * T + (self._sn - self._sd - vd * T) + 0.5 * d_hat_mps2 * T * T
        return s_pred, v_pred
