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


def three_stage_trajectory(vehicle, line, s0, v0, dt=0.002):
    """Fig. 7 by brute force: full traction, coast, then the emergency brake (the train's own
    a_e) until the train is under every limit left on the line (it only slows down then)."""
    eb = vehicle.emergency_brake
    m_eff = vehicle.effective_mass_kg
    speeds = np.linspace(0.0, vehicle.max_speed_mps + 5.0, 2001)
    a_e = vehicle.emergency_deceleration_mps2(speeds)
    limits = line.speed_limits_mps
    s, v, t, path = s0, v0, 0.0, []
    while v > 0 and s < line.length_m:
        grade = float(gradient_force_n(vehicle, line, float(s))) / m_eff
        if t < eb.traction_cutoff_s:
            a = float(vehicle.traction.force_n(float(v))) / m_eff - grade
        elif t < eb.traction_cutoff_s + eb.brake_build_up_s:
            a = -grade
        else:
            a = -float(np.interp(v, speeds, a_e)) - grade
            later = [val for start, val in zip(limits.starts_m, limits.values) if start > s]
            if a < 0 and v <= min(later + [float(line.speed_limit_mps_at(s))]):
                break  # braking, under every limit from here on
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


TRAINS = ("qingdao", "ttobench:CN_Beijing_Subway", "ttobench:CH_Stadler_FLIRT_TPF")


@pytest.mark.parametrize("name", TRAINS)
def test_the_emergency_deceleration_never_exceeds_the_braking_envelope(name):
    from metro_ato.io import load_train

    vehicle = load_train(name)
    v = np.linspace(0.0, vehicle.max_speed_mps, 400)
    a_e = vehicle.emergency_deceleration_mps2(v)
    envelope = vehicle.braking.force_n(v) / vehicle.effective_mass_kg
    assert np.all(a_e <= envelope + 1e-12) and np.all(a_e > 0)
    assert np.all(a_e <= vehicle.emergency_brake.deceleration_at(v) + 1e-12)
    if vehicle.max_deceleration_mps2 is not None:
        assert np.all(a_e <= vehicle.max_deceleration_mps2)


def test_each_train_brakes_on_its_own_figures():
    from metro_ato.io import load_train

    v = np.array([0.0, 10.0, 20.0])
    qingdao = load_train("qingdao")  # declares 1.0 m/s^2, its envelope gives 166 kN
    assert qingdao.emergency_deceleration_mps2(v) == pytest.approx(
        166e3 / qingdao.effective_mass_kg)
    beijing = load_train("ttobench:CN_Beijing_Subway")  # no ETCS data, no friction brake
    assert beijing.emergency_deceleration_mps2(v) == pytest.approx(
        beijing.braking.force_n(v) / beijing.effective_mass_kg)
    assert float(beijing.emergency_deceleration_mps2(20.0)) < 0.8  # power-limited
    flirt = load_train("ttobench:CH_Stadler_FLIRT_TPF")  # ETCS A_brake_emergency x K_dry_rst
    assert flirt.emergency_deceleration_mps2(v) == pytest.approx([0.72, 0.70, 0.68])


@pytest.fixture(scope="module")
def yizhuang_downhill():
    """CN_Songjiazhuang_Yizhuang stop 2 -> 3: a -24 per mille descent, no train length."""
    from metro_ato.io import load_interval, load_train
    from metro_ato.safety import compute_safety_limits

    vehicle = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 2, 3)
    return vehicle, line, compute_safety_limits(vehicle, line)


@pytest.mark.parametrize("s0", [300.0, 1800.0, 2050.0, 2150.0, 2200.0])
def test_the_ebi_of_a_train_without_friction_brake_keeps_it_under_the_line_limit(
        yizhuang_downhill, s0):
    vehicle, line, lim = yizhuang_downhill
    path = three_stage_trajectory(vehicle, line, s0, float(lim.ebi.at(s0)))
    assert np.all(path[:, 1] <= line.speed_limit_mps_at(path[:, 0]) + 1e-3)


def test_the_safety_limit_leaves_the_atp_its_reaction(yizhuang_downhill):
    """A train that neither drives nor brakes, at the permitted speed (less the ATP's own
    margin), is never braked by the plant's ATP (same check, the plant's reaction is shorter
    than the train's stages 1-2); the safety limit is under both the buffered EBI and P."""
    from metro_ato.plant import PlantParams, TrainPlant

    vehicle, line, lim = yizhuang_downhill
    assert np.all(lim.safety.v_mps <= lim.permitted.v_mps + 1e-12)
    assert np.all(lim.permitted.v_mps <= lim.ebi.v_mps + 1e-12)
    room = lim.ebi.v_mps - lim.permitted.v_mps
    assert room.max() > 1.0  # ahead of the 74 and 60 km/h zones and on the descent
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=1.2, lag_s=0.4), limits=lim)
    atp = plant.atp_tables
    for s in np.arange(0.0, line.length_m - 5.0, 3.0):
        v = float(lim.permitted.at(s)) - plant.params.atp_margin_mps - 1e-3
        assert atp.reaction_crossing(atp.cell(s), s, v, 0.0, 0.0) < 0.0, (s, v)
    # and the check can fail: at the EBI itself, on the descent, it brakes
    s = 1000.0
    assert atp.reaction_crossing(atp.cell(s), s, float(lim.ebi.at(s)), 0.0, 0.0) >= 0.0
