"""Line planning with the objective "net": every section's energy-time curve, the allocation,
the certified bounds and the re-planning are of the net electrical energy."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from metro_ato.journey.legs import leg_problem
from metro_ato.journey.planner import plan_journey
from metro_ato.journey.replan import TrainState, cell_objective_j, reallocate, replan
from metro_ato.journey.settings import CurveSettings
from metro_ato.model.energy import with_supply

SETTINGS = CurveSettings(fractions=(0.04, 0.08, 0.12), plan_options={"certify": False},
                         curve_options={"certify": False}, refine_rounds=0, adaptive_rounds=0)


@pytest.fixture(scope="module")
def net_plan(small_journey, template):
    net = replace(template, vehicle=with_supply(template.vehicle, receptivity=0.5),
                  objective="net")
    return plan_journey(small_journey, net, "optimal", SETTINGS)


def test_curve_points_are_net_energies(net_plan):
    for curve in net_plan.curves:
        for point in curve.points:
            if point.result is not None:
                assert point.energy_j == pytest.approx(point.result.electrical.net_j)
    for leg in net_plan.legs:
        assert leg.energy_j == pytest.approx(leg.point.plan.electrical.net_j)
        assert leg.point.plan.electrical.regenerated_j > 0.0


def test_net_bounds_certify_the_legs(net_plan):
    for leg in net_plan.legs:
        drawn = leg.point.plan.electrical.drawn_j
        assert leg.lower_bound_j <= leg.energy_j <= leg.lower_bound_j + 0.01 * drawn


def test_cell_objective_sums_to_the_plans_energy(net_plan, small_plan, small_journey):
    """`cell_objective_j` over a whole leg: the net electrical energy of a net plan
    (Track.electrical_energy), the traction work of a traction plan (the profile's forces)."""
    for plan, energy in ((net_plan, lambda r: r.electrical.net_j),
                         (small_plan, lambda r: r.energy_j)):
        for leg in plan.legs:
            track = leg_problem(plan.template, small_journey, leg.leg).track
            result = leg.point.plan
            assert float(np.sum(cell_objective_j(track, result.profile.v_mps))) == \
                pytest.approx(energy(result), rel=1e-9)


def test_replan_of_a_net_plan_allocates_net_energy(net_plan, small_journey):
    """Re-planning keeps the plan's objective: at a stop, on time, the energy left is the
    last leg's net energy (its traction work differs); mid-section, on the plan, the remainder
    is predicted at the net energy of the plan's tail (negative here: the second half of the
    section brakes and regenerates) and re-planned at about that energy."""
    last = net_plan.legs[1]
    r = replan(net_plan, TrainState(last.departure_s, small_journey.stops[1].position_m, 0.0))
    assert r.remaining_energy_j == pytest.approx(last.energy_j, rel=1e-9)
    assert r.energy_j == pytest.approx(last.point.plan.energy_j, rel=1e-9)
    assert abs(r.energy_j - r.objective_j) > 0.1 * abs(r.objective_j)

    first = net_plan.legs[0]
    k = (len(first.profile.s_m) - 1) // 2
    state = TrainState(first.departure_s + first.profile.t_s[k],
                       first.start_m + first.profile.s_m[k], float(first.profile.v_mps[k]))
    track = leg_problem(net_plan.template, small_journey, first.leg).track
    tail_j = float(np.sum(cell_objective_j(track, first.point.plan.profile.v_mps)[k:]))
    alloc, leg, at_stop = reallocate(net_plan, state)
    assert (leg, at_stop) == (0, False)
    assert alloc.predicted_energy_j[0] == pytest.approx(tail_j, abs=1e3)
    assert tail_j < 0.0
    r = replan(net_plan, state)
    drawn = first.point.plan.electrical.drawn_j
    assert abs(r.objective_j - tail_j) <= 1e-3 * drawn
    assert r.remaining_energy_j == pytest.approx(r.objective_j + last.energy_j, rel=1e-6)
