"""Planning under the fixed line limits, and the TTOBench reference (ms-eetc: 13,175 kJ)."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.io import load_interval, load_train
from metro_ato.planning import PlanningProblem, plan
from tests.conftest import TTOBENCH
from tests.planning.resimulate import ENVELOPE_TOLERANCE, resimulate

MS_EETC_KJ = 13175.0


@pytest.fixture(scope="module")
def ttobench():
    train = load_train(str(TTOBENCH / "trains" / "CH_Stadler_FLIRT_TPF.json"),
                       regenerative_braking=False)
    line = load_interval(str(TTOBENCH / "tracks" / "CH_Stadelhofen_Altstetten.json"), 0, 1)
    return PlanningProblem(train, line, 107.6, speed_limit="line", start_speed_mps=0.1,
                           end_speed_mps=0.1)


def test_line_limit_profiles_stay_under_the_fixed_limit(qingdao):
    vehicle, line, limits = qingdao
    problem = PlanningProblem(vehicle, line, 146.0, speed_limit="line")
    assert problem.track.minimum_running_time_s < 144.0  # faster than under the safety limit
    for method in ("rr-abc", "optimal"):
        r = plan(problem, method, rng=np.random.default_rng(1), budget=600)
        if method == "optimal":
            assert r.lower_bound_j <= r.energy_j <= r.lower_bound_j * 1.01
        assert np.min(limits.fixed.at(r.profile.s_m) - r.profile.v_mps) >= -1e-9
        run, worst = resimulate(vehicle, line, r.profile)
        assert worst <= 1.0 + ENVELOPE_TOLERANCE
        assert run.s_m[-1] == pytest.approx(line.length_m, abs=0.05)


def test_ttobench_optimum_matches_the_published_nlp_solution(ttobench):
    r = plan(ttobench, "optimal")
    assert r.running_time_s <= 107.6 + 1e-9
    assert r.energy_j / 1e3 <= MS_EETC_KJ * 1.005
    assert r.energy_j / 1e3 >= MS_EETC_KJ * 0.98  # same model: not wildly below either
    assert r.lower_bound_j <= r.energy_j <= r.lower_bound_j * 1.01   # certified gap
    assert r.profile.v_mps[0] == pytest.approx(0.1) and r.profile.v_mps[-1] == pytest.approx(0.1)
    run, worst = resimulate(ttobench.vehicle, ttobench.line, r.profile)
    assert worst <= 1.0 + ENVELOPE_TOLERANCE
    assert run.s_m[-1] == pytest.approx(ttobench.line.length_m, abs=0.05)
