"""EBI, warning and safety limits (Sec. 4.1, Fig. 7-9)."""
import math

import numpy as np
import pytest

from metro_ato.model.dynamics import gradient_force_n

KMH = 1 / 3.6


def test_limits_are_nested(qingdao):
    _, _, lim = qingdao
    tol = 1e-9
    assert np.all(lim.safety.v_mps <= lim.ebi.v_mps + tol)
    assert np.all(lim.ebi.v_mps <= lim.emergency_braking.v_mps + tol)
    assert np.all(lim.emergency_braking.v_mps <= lim.fixed.v_mps + tol)
    assert np.min(lim.fixed.v_mps - lim.ebi.v_mps) >= 0
    assert np.max(lim.fixed.v_mps - lim.safety.v_mps) > 5 * KMH  # the buffers do something


def three_stage_trajectory(vehicle, line, s0, v0, dt=0.001):
    """Fig. 7 by brute force: full traction, coast, then the emergency brake to standstill."""
    eb = vehicle.emergency_brake
    m_eff = vehicle.effective_mass_kg
    s, v, t, path = s0, v0, 0.0, []
    while v > 0 and s < line.length_m:
        grade = float(gradient_force_n(vehicle, line, s)) / m_eff
        if t < eb.traction_cutoff_s:
            a = float(vehicle.traction.force_n(v)) / m_eff - grade
        elif t < eb.traction_cutoff_s + eb.brake_build_up_s:
            a = -grade
        else:
            a = -float(vehicle.emergency_deceleration_mps2(v)) - grade
        s, v, t = s + v * dt, v + a * dt, t + dt
        path.append((s, v))
    return np.array(path) if path else np.zeros((0, 2))


@pytest.mark.parametrize("s0", [50.0, 600.0, 780.0, 840.0, 870.0, 1500.0, 1790.0, 1820.0])
def test_emergency_brake_from_the_ebi_curve_never_exceeds_the_fixed_limit(qingdao, s0):
    vehicle, line, lim = qingdao
    v0 = float(lim.ebi.at(s0))
    path = three_stage_trajectory(vehicle, line, s0, v0)
    assert np.all(path[:, 1] <= line.speed_limit_mps_at(path[:, 0]) + 1e-3)
    # and EBI is tight: 1 km/h more would cross the limit somewhere near a drop
    if 760 < s0 < 900 or 1700 < s0 < 1831:
        faster = three_stage_trajectory(vehicle, line, s0, v0 + 1 * KMH)
        assert np.any(faster[:, 1] > line.speed_limit_mps_at(faster[:, 0]))


def test_ebi_below_fixed_limit_by_the_stage_one_gain(qingdao):
    vehicle, line, lim = qingdao
    # far from changes, on a level section: EBI = V_L - a_t * t_1 (approximately)
    v = float(lim.ebi.at(50.0))
    a_t = float(vehicle.traction.force_n(v)) / vehicle.effective_mass_kg
    assert v == pytest.approx(60 * KMH - a_t * vehicle.emergency_brake.traction_cutoff_s,
                              abs=0.05)


def test_warning_limit_holds_one_train_length_buffers(qingdao):
    vehicle, _, lim = qingdao
    L = vehicle.length_m
    # a higher limit (from 175 m) starts only when the whole train has left the lower zone
    assert float(lim.safety.at(175 + L - 2)) <= 60 * KMH
    assert float(lim.safety.at(175 + L + 3)) > 65 * KMH
    # a lower limit (from 900 m) is met one train length early
    assert float(lim.safety.at(900 - L + 1)) <= float(lim.ebi.at(905.0)) + 1e-9
    assert float(lim.safety.at(900 - L - 100)) > float(lim.ebi.at(905.0))


def test_sampled_curve_never_reads_above_its_samples(qingdao):
    _, _, lim = qingdao
    s = np.linspace(0, 2045, 100_003)
    k = np.clip(np.searchsorted(lim.safety.s_m, s, side="right") - 1, 0, len(lim.safety.s_m) - 2)
    assert np.all(lim.safety.at(s) <= np.maximum(lim.safety.v_mps[k], lim.safety.v_mps[k + 1]))
    assert np.all(lim.safety.at(s) <= lim.fixed.at(s))
    assert math.isclose(float(lim.safety.at(0.0)), float(lim.safety.v_mps[0]))
