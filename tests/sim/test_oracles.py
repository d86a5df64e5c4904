"""Oracle tests of the model and the simulator: closed forms the integration must reproduce."""
import math

import numpy as np
import pytest

from metro_ato.metrics import traction_energy_j
from metro_ato.model import (
    DavisResistance,
    Line,
    PiecewiseConstant,
    Station,
    TabulatedEnvelope,
    Vehicle,
)
from metro_ato.model.dynamics import total_resistance_n
from metro_ato.sim import Mode, Phase, simulate_phases

MASS_KG, GAMMA = 200_000.0, 0.1
M_EFF = MASS_KG * (1 + GAMMA)


def level_line(length_m=20_000.0, gradient=0.0):
    return Line("level", length_m, PiecewiseConstant((0.0,), (gradient,)),
                PiecewiseConstant((0.0,), (40.0,)),
                (Station("a", 0.0), Station("b", length_m)))


def flat_vehicle(force_n=100_000.0, brake_n=150_000.0, davis=DavisResistance(0.0)):
    top = 40.0
    return Vehicle("oracle", MASS_KG, GAMMA, 100.0, top, davis,
                   TabulatedEnvelope((0.0, top), (force_n, force_n)),
                   TabulatedEnvelope((0.0, top), (brake_n, brake_n)))


def test_constant_force_constant_resistance_matches_closed_form():
    veh = flat_vehicle(davis=DavisResistance(10_000.0))
    run = simulate_phases(veh, level_line(), [Phase(Mode.TRACTION, until_s_m=1000.0)], dt_s=0.1)
    a = (100_000.0 - 10_000.0) / M_EFF
    t_end = math.sqrt(2 * 1000.0 / a)
    assert run.t_s[-1] == pytest.approx(t_end, rel=1e-9)
    assert run.v_mps[-1] == pytest.approx(a * t_end, rel=1e-9)
    np.testing.assert_allclose(run.s_m, 0.5 * a * run.t_s ** 2, rtol=1e-9, atol=1e-9)


def test_constant_force_quadratic_resistance_matches_tanh_solution():
    # M dv/dt = A - B v^2  ->  v(t) = sqrt(A/B) tanh(sqrt(A B) t / M)
    A, B = 100_000.0, 60.0
    veh = flat_vehicle(davis=DavisResistance(0.0, 0.0, B))
    run = simulate_phases(veh, level_line(), [Phase(Mode.TRACTION, until_s_m=3000.0)], dt_s=0.01)
    exact = math.sqrt(A / B) * np.tanh(math.sqrt(A * B) * run.t_s / M_EFF)
    np.testing.assert_allclose(run.v_mps, exact, rtol=2e-3, atol=1e-3)


def test_half_control_factor_halves_the_force():
    veh = flat_vehicle()
    run = simulate_phases(veh, level_line(), [Phase(Mode.TRACTION, mu=0.5, until_s_m=100.0)])
    assert run.traction_n[0] == pytest.approx(50_000.0)


@pytest.mark.parametrize("v0", [5.0, 12.5, 22.0])
def test_braking_distance_is_v_squared_over_two_a(v0):
    veh = flat_vehicle(brake_n=150_000.0)
    run = simulate_phases(veh, level_line(), [Phase(Mode.BRAKE)], dt_s=0.1, v0_mps=v0)
    decel = 150_000.0 / M_EFF
    assert run.stopped
    assert run.s_m[-1] == pytest.approx(v0 ** 2 / (2 * decel), rel=1e-9)
    assert run.t_s[-1] == pytest.approx(v0 / decel, rel=1e-9)


def test_gradient_decelerates_with_static_mass_only():
    veh = flat_vehicle()
    run = simulate_phases(veh, level_line(gradient=10.0), [Phase(Mode.COAST, until_s_m=50.0)],
                          v0_mps=10.0)
    expected = -MASS_KG * 9.81 * math.sin(math.atan(0.010)) / M_EFF
    assert run.a_mps2[0] == pytest.approx(expected, rel=1e-12)


def test_energy_equals_work_of_traction_and_balances_kinetic_energy(qingdao):
    """E = sum F_j X_j (Eq. 11-13) is the integral of F dx; the work-energy theorem closes it."""
    vehicle, line, _ = qingdao
    phases = [Phase(Mode.TRACTION, until_s_m=600.0), Phase(Mode.CRUISE, until_s_m=1200.0),
              Phase(Mode.COAST, until_s_m=1500.0), Phase(Mode.BRAKE)]
    run = simulate_phases(vehicle, line, phases, dt_s=0.1)
    energy = traction_energy_j(run.s_m, run.traction_n)
    ds = np.diff(run.s_m)
    integral = float(np.sum(run.traction_n[:-1] * ds))
    assert energy == pytest.approx(integral, rel=1e-12)
    resist = total_resistance_n(vehicle, line, run.s_m[:-1], run.v_mps[:-1])
    kinetic = 0.5 * vehicle.effective_mass_kg * (run.v_mps[-1] ** 2 - run.v_mps[0] ** 2)
    losses = float(np.sum((resist + run.braking_n[:-1]) * ds))
    assert energy == pytest.approx(kinetic + losses, rel=1e-9)
    # and an independent trapezoid of F(s) over the traction phase agrees to the step size
    trac = run.mode[:-1] == Mode.TRACTION
    trap = np.trapezoid(run.traction_n[:-1][trac], run.s_m[:-1][trac])
    assert float(np.sum(run.traction_n[:-1][trac] * ds[trac])) == pytest.approx(trap, rel=2e-3)


def test_phases_switch_exactly_at_their_positions(qingdao):
    vehicle, line, _ = qingdao
    run = simulate_phases(vehicle, line, [Phase(Mode.TRACTION, until_s_m=333.3),
                                          Phase(Mode.COAST, until_v_mps=10.0),
                                          Phase(Mode.BRAKE)], dt_s=0.5)
    assert np.any(np.isclose(run.s_m, 333.3, atol=1e-9))
    assert np.any(np.isclose(run.v_mps, 10.0, atol=1e-9))
    assert run.stopped and run.v_mps[-1] == 0.0


def test_cruise_holds_speed_on_a_climb(qingdao):
    vehicle, line, _ = qingdao
    run = simulate_phases(vehicle, line, [Phase(Mode.CRUISE, until_s_m=1900.0)], dt_s=0.1,
                          v0_mps=18.0, s0_m=1100.0)
    assert np.max(np.abs(run.v_mps - 18.0)) < 1e-6


def test_a_first_cruise_phase_holds_its_own_speed(qingdao):
    vehicle, line, _ = qingdao
    run = simulate_phases(vehicle, line, [Phase(Mode.CRUISE, until_s_m=1500.0,
                                                cruise_v_mps=17.0)], dt_s=0.1,
                          v0_mps=18.0, s0_m=1100.0)
    assert abs(run.v_mps[-1] - 17.0) < 1e-3   # not the 18 m/s it started at


def test_a_phase_that_ends_where_it_starts_is_passed_by(qingdao):
    vehicle, line, _ = qingdao
    phases = [Phase(Mode.TRACTION, until_s_m=300.0, until_v_mps=30.0),
              Phase(Mode.CRUISE, until_s_m=300.0), Phase(Mode.COAST, until_s_m=400.0)]
    run = simulate_phases(vehicle, line, phases, dt_s=0.1)
    assert run.message == "phases exhausted" and run.s_m[-1] == pytest.approx(400.0)
    assert int(Mode.CRUISE) not in set(run.mode.tolist())
