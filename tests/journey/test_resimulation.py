"""A planned profile re-simulated by metro_ato.sim (metro_ato.journey.verify) runs in its stated
time with its stated traction energy, within 0.1 %, with the control factors it states and
never above the safety limit: short Yizhuang sections, one with a gradient change inside a
cell crossed at full traction (2 -> 3), one that climbs to the line limit (4 -> 5) and one that
cruises at the limit through cells whose gradient changes inside them (0 -> 1), where a
constant control over the cell would bulge above the limit."""
import pytest

from metro_ato.io import load_interval
from metro_ato.journey.verify import resimulate
from metro_ato.planning import PlanningProblem, plan
from metro_ato.planning.problem import section_limits
from tests.journey.conftest import (ENVELOPE_TOLERANCE, RESIM_ENERGY_TOLERANCE,
                                    RESIM_TIME_TOLERANCE, YIZHUANG)


@pytest.mark.parametrize("section, factor", [(2, 1.15), (4, 1.05), (0, 1.05)])
def test_an_exact_plan_resimulates_to_its_time_and_energy(template, section, factor):
    line = load_interval(YIZHUANG, section, section + 1)
    fastest = PlanningProblem(template.vehicle, line, 1e4)
    problem = PlanningProblem(template.vehicle, line,
                              round(factor * fastest.track.minimum_running_time_s, 1))
    result = plan(problem, "optimal", certify=False)
    limit = section_limits(template.vehicle, line).safety
    check = resimulate(template.vehicle, line, result.profile, result.energy_j, limit)
    assert abs(check.time_error) <= RESIM_TIME_TOLERANCE
    assert abs(check.energy_error) <= RESIM_ENERGY_TOLERANCE
    assert check.worst_control_factor <= 1.0 + ENVELOPE_TOLERANCE
    assert not check.above_limit, check
    assert abs(check.end_error_m) <= 0.05   # where it stops against the plan's stop
