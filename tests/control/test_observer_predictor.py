"""The disturbance observer (Eq. 53-57) and the delay predictor (exact, and the Pade model of
Eq. 32-34) against the plant."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.control import DisturbanceObserver, DisturbanceObserverParams
from metro_ato.control.predictor import DelayPredictor, pade_coefficients
from metro_ato.model.dynamics import total_resistance_n
from metro_ato.plant import PlantParams, TrainPlant


def test_pade_coefficients_of_eq_34():
    q1, q2, q3 = pade_coefficients(1.0, 0.3)  # lambda = 2
    assert (q1, q2, q3) == pytest.approx((0.15, 0.8, 0.5))


def _prediction_errors(exact: bool) -> np.ndarray:
    """(distance, speed) error of the prediction T_d ahead on a kinematic plant (the commands
    through the exact delay and lag), per step: 15 s at 0.5 m/s^2, then 15 s at -0.3."""
    from metro_ato.plant.actuator import DelayLine, lag_factor
    delay, lag = 1.0, 0.3
    pred = DelayPredictor(delay, lag, 0.01, exact=exact)
    line_, alpha = DelayLine(delay, 0.01), lag_factor(lag, 0.01)
    ac = s = v = 0.0
    preds, truth = [], []
    for u in [0.5] * 1500 + [-0.3] * 1500:
        preds.append(pred.predict(s, v, 0.0))
        truth.append((s, v))
        pred.update(u)
        ac += alpha * (line_.push(u) - ac)
        s += (v + 0.5 * ac * 0.01) * 0.01
        v += ac * 0.01
    n = 100
    return np.array([(p[0] - t[0], p[1] - t[1]) for p, t in zip(preds[:-n], truth[n:])])


def test_exact_predictor_predicts_the_nominal_plant():
    err = _prediction_errors(exact=True)
    assert np.max(np.abs(err[:, 1])) < 1e-9   # speed, through both steps of the command
    assert np.max(np.abs(err[:, 0])) < 1e-9   # distance


def test_pade_predictor_is_exact_for_slow_commands_and_close_after_steps():
    err = _prediction_errors(exact=False)
    assert np.max(np.abs(err[1000:1400, 1])) < 1e-8   # steady command: speed exact,
    assert np.max(np.abs(err[1000:1400, 0])) < 5e-3   # distance within half a step
    assert 0.01 < np.max(np.abs(err[:, 1])) < 0.1  # after a 0.8 m/s^2 step: a transient


def test_observer_recovers_the_resistance_on_a_grade(scenario):
    vehicle, line, _ = scenario
    delay, lag = 0.8, 0.2
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay, lag_s=lag))
    dob = DisturbanceObserver(DisturbanceObserverParams(delay_s=delay, lag_s=lag,
                                                        filter_s=0.4))
    plant.reset(s0_m=500.0, v0_mps=15.0)  # on the 10 per mille climb
    u_prev, est = 0.0, 0.0
    for k in range(1500):
        u = 0.25 + 0.05 * np.sin(0.5 * k * 0.01)
        est = dob.update(u_prev, plant.state.v_mps)
        plant.step(u)
        u_prev = u
    st = plant.state
    true_d = -float(total_resistance_n(vehicle, line, st.s_m, st.v_mps)) / \
        vehicle.effective_mass_kg
    assert est == pytest.approx(true_d, abs=2e-3)


def test_observer_is_frozen_at_standstill():
    dob = DisturbanceObserver(DisturbanceObserverParams(delay_s=0.0, lag_s=0.1))
    for _ in range(300):
        est = dob.update(-1.0, 0.0)  # braking while held: no motion, nothing to learn
    assert est == 0.0
