"""KPIs as pure functions of a run (Eq. 11-17, Tables 6 and 9)."""
import numpy as np
import pytest

from metro_ato.metrics import (
    arrival_time_error_s,
    average_jerk_mps3,
    jerk_mps3,
    run_kpis,
    speed_errors_mps,
    stop_error_m,
    traction_energy_j,
)
from metro_ato.sim import Mode, Phase, simulate_phases


def test_energy_counts_traction_only():
    s = np.array([0.0, 10.0, 30.0, 40.0])
    assert traction_energy_j(s, [100.0, 0.0, 50.0, 999.0]) == pytest.approx(100 * 10 + 50 * 10)
    assert traction_energy_j(s, [-100.0, -5.0, 0.0, 0.0]) == 0.0


def test_average_jerk_is_total_variation_over_time():
    t = np.arange(0, 11, 1.0)  # 10 s
    a = np.array([0, 0.5, 0.5, 0.5, 0.0, 0.0, -0.4, -0.4, -0.4, 0.0, 0.0])
    # |+0.5| + |-0.5| + |-0.4| + |+0.4| = 1.8 m/s^2 over 10 s; the last sample is not a step
    assert average_jerk_mps3(t, a) == pytest.approx(1.8 / 10)
    assert np.max(np.abs(jerk_mps3(t, a))) == pytest.approx(0.5)


def test_average_jerk_does_not_depend_on_the_step(qingdao):
    vehicle, line, _ = qingdao
    phases = [Phase(Mode.TRACTION, until_s_m=700), Phase(Mode.COAST, until_s_m=1500),
              Phase(Mode.BRAKE)]
    coarse = simulate_phases(vehicle, line, phases, dt_s=0.2)
    fine = simulate_phases(vehicle, line, phases, dt_s=0.02)
    assert average_jerk_mps3(coarse.t_s, coarse.a_mps2) == pytest.approx(
        average_jerk_mps3(fine.t_s, fine.a_mps2), rel=0.02)


def test_signs_of_time_and_stop_errors():
    assert arrival_time_error_s(147.0, 148.5) == pytest.approx(-1.5)  # late
    assert stop_error_m(2045.3, 2045.0) == pytest.approx(0.3)  # overshoot
    np.testing.assert_allclose(speed_errors_mps([1, 2, 3], [1.5, 2, 2]), [0.5, 0, 1])


def test_run_kpis_on_a_real_run(qingdao):
    vehicle, line, limits = qingdao
    run = simulate_phases(vehicle, line, [Phase(Mode.TRACTION, until_s_m=600),
                                          Phase(Mode.CRUISE, until_s_m=1650),
                                          Phase(Mode.BRAKE)], dt_s=0.1)
    k = run_kpis(run.t_s, run.s_m, run.v_mps, run.a_mps2, run.traction_n, planned_time_s=160,
                 stop_position_m=line.length_m, limit_at=limits.safety.at,
                 v_ref_mps=run.v_mps + 0.1)
    assert k.energy_kJ == pytest.approx(traction_energy_j(run.s_m, run.traction_n) / 1e3)
    assert k.energy_kWh == pytest.approx(k.energy_kJ / 3600)
    assert k.avg_speed_error_mps == pytest.approx(0.1) and k.max_speed_error_mps == pytest.approx(0.1)
    assert k.arrival_time_error_s == pytest.approx(160 - run.running_time_s)
    assert k.stop_error_m == pytest.approx(run.s_m[-1] - line.length_m)
    assert k.min_safety_margin_mps == pytest.approx(
        float(np.min(limits.safety.at(run.s_m) - run.v_mps)))
    assert set(k.as_dict()) >= {"energy_kJ", "avg_jerk_mps3", "stop_error_m"}
