"""The objective "net" (net electrical energy at the current collector) in every planning
method: the exact method's certified bound stays below what any profile achieves, the
net-optimal plan is never worse in net energy than the traction-optimal one, and with a
lossless chain and no regeneration credit the two objectives agree."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from metro_ato.io import load_train
from metro_ato.model.energy import with_supply
from metro_ato.model.line import Line, PiecewiseConstant, Station
from metro_ato.planning import PlanningProblem, plan
from metro_ato.planning.bound import _Relaxation

# 900 m with a 25 per mille descent in the middle third
DIP = Line("dip", 900.0, PiecewiseConstant((0.0, 300.0, 600.0), (0.0, -25.0, 0.0)),
           PiecewiseConstant((0.0,), (22.0,)), (Station("a", 0.0), Station("b", 900.0)))
TRIP_S = 78.0


def _train(traction_efficiency=1.0, regeneration_efficiency=1.0, receptivity=1.0):
    base = load_train("ttobench:CN_Beijing_Subway")
    chain = replace(base.electrical, traction_efficiency=traction_efficiency,
                    regeneration_efficiency=regeneration_efficiency)
    return with_supply(replace(base, electrical=chain), receptivity=receptivity,
                       auxiliary_power_kw=120.0)


@pytest.fixture(scope="module")
def lossless():
    """A lossless chain with full receptivity: regenerative braking costs nothing, so the
    net-optimal profile differs from the traction-optimal one."""
    vehicle = _train()
    traction = PlanningProblem(vehicle, DIP, TRIP_S)
    net = PlanningProblem(vehicle, DIP, TRIP_S, objective="net")
    return net, plan(traction, "optimal"), plan(net, "optimal")


def test_net_optimum_beats_the_traction_optimum_in_net_energy(lossless):
    net, by_traction, by_net = lossless
    counted = net.track.electrical_energy(0.5 * by_traction.profile.v_mps ** 2)
    assert by_net.success, by_net.message
    assert abs(by_net.running_time_s - TRIP_S) <= 0.05
    # a real saving here (about 1.4 % of the net energy), not just rounding
    assert by_net.electrical.net_j < counted.net_j - 0.005 * abs(counted.net_j)
    # ... bought with more traction work (it brakes where the other coasts)
    assert by_net.energy_j > by_traction.energy_j


def test_the_net_bound_is_below_every_profile_of_the_problem(lossless):
    net, by_traction, by_net = lossless
    bound = by_net.lower_bound_j
    assert bound <= by_net.electrical.net_j
    relax = _Relaxation(net)
    for result in (by_traction, by_net):
        e = 0.5 * result.profile.v_mps ** 2
        assert relax.violation(e) <= 1e-9
        assert bound <= net.track.electrical_energy(e).net_j
    gap = (by_net.electrical.net_j - bound) / by_net.electrical.drawn_j
    assert 0.0 <= gap <= 0.005


def test_heuristic_profiles_with_objective_net_lie_in_the_relaxation(lossless):
    net, _, by_net = lossless
    for method in ("rr-abc", "cruise"):
        result = plan(net, method, rng=np.random.default_rng(3), budget=600)
        own = replace(net, trip_time_s=max(TRIP_S, result.running_time_s))
        e = 0.5 * result.profile.v_mps ** 2
        assert _Relaxation(own).violation(e) <= 1e-9, method
        if result.running_time_s <= TRIP_S:
            assert by_net.lower_bound_j <= result.electrical.net_j, method
        # the fitness is the net energy plus the penalties, never below the net energy
        assert result.fun >= result.electrical.net_j - 1e-6, method


def test_without_regeneration_credit_net_is_the_traction_work_over_the_efficiency():
    vehicle = _train(traction_efficiency=0.8, receptivity=0.0)
    traction = plan(PlanningProblem(vehicle, DIP, TRIP_S), "optimal")
    net = plan(PlanningProblem(vehicle, DIP, TRIP_S, objective="net"), "optimal")
    aux = 120e3 * TRIP_S
    # the same optimum, up to the exact method's certified gaps
    assert net.electrical.net_j == pytest.approx(traction.energy_j / 0.8 + aux, rel=2e-3)
    assert net.lower_bound_j == pytest.approx(traction.lower_bound_j / 0.8 + aux, rel=2e-3)
    assert net.electrical.regenerated_j == 0.0
