"""Energy at the current collector (model/energy.py): the bookkeeping identities on a
simulated run and on a planned profile, and the train files' electrical data."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from metro_ato.errors import ParameterError
from metro_ato.io import load_interval, load_train
from metro_ato.metrics import traction_energy_j
from metro_ato.model.energy import TractionChain, vehicle_electrical_energy, with_supply
from metro_ato.planning import PlanningProblem, plan
from metro_ato.sim.flat_out import flat_out_run


@pytest.fixture(scope="module")
def beijing_run():
    vehicle = load_train("ttobench:CN_Beijing_Subway")
    line = load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 1, 2)
    return vehicle, line, flat_out_run(vehicle, line)


def test_identities_on_a_simulated_run(beijing_run):
    vehicle, _, run = beijing_run
    vehicle = with_supply(vehicle, receptivity=0.6, auxiliary_power_kw=150.0)
    chain = vehicle.electrical
    el = vehicle_electrical_energy(vehicle, run.s_m, run.v_mps, run.traction_n, run.braking_n,
                                   float(run.t_s[-1]))
    work = traction_energy_j(run.s_m, run.traction_n)
    braking_work = float(np.sum(run.braking_n[:-1] * np.diff(run.s_m)))
    assert el.drawn_j * chain.traction_efficiency == pytest.approx(work, rel=1e-12)
    # the flat-out run brakes at the envelope: the electric brake takes part of it, not all
    electric = el.regenerated_j / chain.regeneration_credit
    assert 0.0 < electric < braking_work
    assert el.auxiliary_j == pytest.approx(150e3 * run.t_s[-1])
    assert el.net_j == pytest.approx(el.drawn_j - el.regenerated_j + el.auxiliary_j)
    none = vehicle_electrical_energy(with_supply(vehicle, receptivity=0.0), run.s_m, run.v_mps,
                                     run.traction_n, run.braking_n, float(run.t_s[-1]))
    assert none.regenerated_j == 0.0 and none.drawn_j == el.drawn_j


def test_no_regeneration_below_the_fade_out_speed(beijing_run):
    vehicle, _, run = beijing_run
    slow = run.v_mps < vehicle.electrical.fade_speed_mps
    assert np.any(slow[:-1] & (run.braking_n[:-1] > 0))   # the run does brake that slowly
    assert np.all(vehicle.electric_brake_force_n(run.v_mps[slow]) == 0.0)
    faded = replace(vehicle, electrical=replace(vehicle.electrical, fade_speed_mps=0.0))
    args = (run.s_m, run.v_mps, run.traction_n, run.braking_n, float(run.t_s[-1]))
    assert (vehicle_electrical_energy(faded, *args).regenerated_j
            > vehicle_electrical_energy(vehicle, *args).regenerated_j)


def test_a_plan_reports_the_same_bookkeeping(qingdao):
    vehicle, line, _ = qingdao
    result = plan(PlanningProblem(vehicle, line, 150.0), "optimal", certify=False)
    chain = vehicle.electrical
    el = result.electrical
    assert el.drawn_j * chain.traction_efficiency == pytest.approx(result.energy_j, rel=1e-9)
    assert el.auxiliary_j == pytest.approx(chain.auxiliary_power_w * result.running_time_s)
    # the profile's own braking, re-counted from its samples, regenerates as much
    p = result.profile
    m = vehicle.effective_mass_kg
    a = p.a_mps2[:-1]
    track = PlanningProblem(vehicle, line, 150.0).track
    force = m * (a + track.resistance(np.arange(track.n_cells), p.v_mps[:-1]))
    braking = np.append(np.maximum(-force, 0.0), 0.0)
    again = vehicle_electrical_energy(vehicle, p.s_m, p.v_mps, result.traction_n, braking,
                                      result.running_time_s)
    assert again.regenerated_j == pytest.approx(el.regenerated_j, rel=1e-3)


def test_bundled_trains_carry_their_electrical_data():
    qingdao = load_train("qingdao").electrical
    assert (qingdao.traction_efficiency, qingdao.regeneration_efficiency) == (0.7, 0.8)
    assert qingdao.auxiliary_power_w == 180e3 and qingdao.receptivity == 1.0
    flirt = load_train("ttobench:CH_Stadler_FLIRT_TPF").electrical
    assert flirt.traction_efficiency == pytest.approx(0.9)
    assert flirt.electric_brake.max_force_n == 200e3   # the pneumatic brake regenerates nothing
    assert load_train("ttobench:CH_Stadler_FLIRT_TPF", regenerative_braking=False) \
        .electric_brake_force_n(10.0) == 0.0


@pytest.mark.parametrize("field, value", [("receptivity", 1.5), ("receptivity", -0.1),
                                          ("auxiliary_power_w", -1.0),
                                          ("traction_efficiency", 0.0),
                                          ("regeneration_efficiency", math.nan)])
def test_bad_electrical_parameters(field, value):
    with pytest.raises(ParameterError, match=field):
        TractionChain(**{field: value})
