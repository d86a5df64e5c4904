"""Oracles and contracts of the delayed train plant (Eq. 27-31)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from metro_ato.errors import ParameterError
from metro_ato.model.dynamics import acceleration_mps2, total_resistance_n
from metro_ato.plant import DelayLine, PlantParams, TrainPlant
from metro_ato.sim import Mode, Phase, simulate_phases


def drive(plant: TrainPlant, commands) -> np.ndarray:
    plant.reset()
    rows = [plant.step(u) for u in commands]
    return np.array([(r.t_s, r.s_m, r.v_mps, r.a_mps2, r.actuator_mps2) for r in rows])


def test_zero_delay_zero_lag_plant_equals_the_foundation_model(scenario):
    vehicle, line, _ = scenario
    # A fine envelope table: the only difference left is its interpolation (Eq. 2 is cubic).
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.0, lag_s=0.0, dt_s=0.01,
                                                  speed_table_step_mps=0.001))
    out = drive(plant, [10.0] * 3000)  # far above the envelope: full traction for 30 s
    run = simulate_phases(vehicle, line, [Phase(Mode.TRACTION, 1.0, until_s_m=1e9)],
                          dt_s=0.01, t_max_s=30.0)
    n = len(out)
    assert np.allclose(out[:, 1], run.s_m[1:n + 1], rtol=0, atol=1e-4)
    assert np.allclose(out[:, 2], run.v_mps[1:n + 1], rtol=0, atol=1e-6)
    # and with a partial command on the grade, step by step against Eq. 1
    plant.reset(s0_m=500.0, v0_mps=15.0)
    for _ in range(200):
        s, v = plant.state.s_m, plant.state.v_mps
        st = plant.step(0.3)
        expected = float(acceleration_mps2(vehicle, line, s, v,
                                           0.3 * vehicle.effective_mass_kg, 0.0))
        assert st.a_mps2 == pytest.approx(expected, abs=1e-9)


def test_pure_delay_shifts_the_response_by_t_d(scenario):
    vehicle, line, _ = scenario
    rng = np.random.default_rng(3)
    commands = np.clip(np.cumsum(rng.normal(0, 0.05, 2000)), -0.8, 0.5).tolist()
    base = drive(TrainPlant(vehicle, line, PlantParams(delay_s=0.0, lag_s=0.0)), commands)
    late = drive(TrainPlant(vehicle, line, PlantParams(delay_s=0.8, lag_s=0.0)), commands)
    n = 80
    assert np.all(late[:n, 1] == 0.0)  # nothing moves before T_d
    assert np.allclose(late[n:, 2], base[:-n, 2], atol=1e-9)
    assert np.allclose(late[n:, 1], base[:-n, 1], atol=1e-9)


def test_lag_step_response_is_one_minus_exp(scenario):
    vehicle, line, _ = scenario
    tau = 0.3
    out = drive(TrainPlant(vehicle, line, PlantParams(delay_s=0.0, lag_s=tau)), [0.4] * 300)
    t = out[:, 0]
    assert np.allclose(out[:, 4], 0.4 * (1.0 - np.exp(-t / tau)), atol=1e-12)


def test_fractional_delay_interpolates():
    line = DelayLine(0.025, 0.01)
    out = [line.push(float(k)) for k in range(10)]
    assert out[5] == pytest.approx(2.5)


def test_train_never_rolls_backwards(scenario):
    vehicle, line, _ = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.0, lag_s=0.0))
    plant.reset(s0_m=600.0)  # on the 10 per mille climb
    for u in [-1.0] * 100 + [0.01] * 100:  # braking, then traction below the resistance
        st = plant.step(u)
        assert st.v_mps == 0.0 and st.s_m == 600.0
    plant.reset(s0_m=600.0, v0_mps=0.5)
    states = [plant.step(-1.0) for _ in range(300)]
    assert all(b.s_m >= a.s_m for a, b in zip(states, states[1:]))
    assert states[-1].v_mps == 0.0


def test_mass_and_resistance_mismatch_change_the_response(scenario):
    vehicle, line, _ = scenario
    heavy = TrainPlant(vehicle, line, PlantParams(delay_s=0.0, lag_s=0.0, mass_error_pct=10.0))
    heavy.reset(s0_m=10.0, v0_mps=5.0)
    a = heavy.step(0.4).a_mps2
    resist = float(total_resistance_n(vehicle, line, 10.0, 5.0)) - vehicle.davis.force_n(5.0)
    m_true = 1.1 * vehicle.effective_mass_kg
    expected = (0.4 * vehicle.effective_mass_kg - vehicle.davis.force_n(5.0)
                - 1.1 * resist) / m_true
    assert a == pytest.approx(float(expected), rel=1e-9)
    draggy = TrainPlant(vehicle, line, PlantParams(delay_s=0.0, lag_s=0.0,
                                                   resistance_error_pct=20.0))
    draggy.reset(s0_m=10.0, v0_mps=5.0)
    nominal = TrainPlant(vehicle, line, PlantParams(delay_s=0.0, lag_s=0.0))
    nominal.reset(s0_m=10.0, v0_mps=5.0)
    extra = (nominal.step(0.0).a_mps2 - draggy.step(0.0).a_mps2) * vehicle.effective_mass_kg
    assert extra == pytest.approx(0.2 * float(vehicle.davis.force_n(5.0)), rel=1e-6)


def test_noise_is_seeded(scenario):
    vehicle, line, _ = scenario
    params = PlantParams(speed_noise_std_mps=0.05, disturbance_std_mps2=0.02)

    def run(seed):
        plant = TrainPlant(vehicle, line, params, np.random.default_rng(seed))
        return [plant.step(0.3).v_measured_mps for _ in range(500)]

    assert run(1) == run(1)
    assert run(1) != run(2)
    with pytest.raises(ParameterError, match="rng"):
        TrainPlant(vehicle, line, params)


def test_non_finite_command_brakes(scenario):
    vehicle, line, _ = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.0, lag_s=0.0))
    plant.reset(s0_m=100.0, v0_mps=10.0)
    st = plant.step(math.nan)
    assert st.traction_n == 0.0 and st.braking_n == pytest.approx(
        float(vehicle.braking.force_n(10.0)))


@pytest.mark.parametrize("field, value, text", [
    ("delay_s", -0.1, "delay_s = -0.1"), ("lag_s", -1.0, "lag_s = -1.0"),
    ("dt_s", 0.0, "dt_s = 0.0"), ("mass_error_pct", -80.0, "mass_error_pct"),
    ("speed_noise_std_mps", math.nan, "speed_noise_std_mps"),
])
def test_bad_plant_parameters_are_rejected(field, value, text):
    with pytest.raises(ParameterError, match=text):
        PlantParams(**{field: value})
