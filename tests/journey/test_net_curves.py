"""Line planning with the objective "net": every section's energy-time curve, the allocation
and the certified bounds are of the net electrical energy."""
from __future__ import annotations

from dataclasses import replace

import pytest

from metro_ato.journey.planner import plan_journey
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
