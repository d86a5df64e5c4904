"""A small journey planned once per module: stops 1..3 of the Yizhuang line (two sections,
1275 m and 2366 m) with the Beijing train, 30 s dwell, 8 % supplement."""
import pytest

from metro_ato.io import load_line, load_train
from metro_ato.journey.planner import plan_journey
from metro_ato.journey.timetable import plain_journey
from metro_ato.planning import PlanningProblem

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"
# The re-simulation (metro_ato.journey.verify) drives each planned cell with one control
# factor: issue 13's target is agreement within 0.1 % in time and energy (BENCHMARKS.md, line
# section, reports every leg of the whole line).
RESIM_TIME_TOLERANCE = 1e-3
RESIM_ENERGY_TOLERANCE = 1e-3
ENVELOPE_TOLERANCE = 2e-3   # the planner reads the envelopes from 0.01 m/s tables


@pytest.fixture(scope="session")
def track():
    return load_line(YIZHUANG)


@pytest.fixture(scope="session")
def template(track):
    return PlanningProblem(load_train("ttobench:CN_Beijing_Subway"), track.interval(0, 1), 1.0)


@pytest.fixture(scope="session")
def small_journey(track, template):
    return plain_journey(track, template, 1, 3, "up", 30.0, supplement=0.08)


@pytest.fixture(scope="session")
def small_plan(small_journey, template):
    return plan_journey(small_journey, template, "optimal")
