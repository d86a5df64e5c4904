"""A small service planned once per session: stops 1..3 of the Yizhuang line (two sections)
with the Beijing train, 30 s dwell, 8 % supplement, up and down."""
import pytest

from metro_ato.io import load_line, load_train
from metro_ato.journey.planner import plan_journey
from metro_ato.journey.settings import CurveSettings
from metro_ato.journey.timetable import plain_journey
from metro_ato.planning import PlanningProblem

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"
SETTINGS = CurveSettings(split_passing=False, certify=False, adaptive_rounds=0, refine_rounds=0)


@pytest.fixture(scope="session")
def vehicle():
    return load_train("ttobench:CN_Beijing_Subway")


@pytest.fixture(scope="session")
def service_plans(vehicle):
    track = load_line(YIZHUANG)
    template = PlanningProblem(vehicle, track.interval(0, 1), 1.0, braking_share=0.9,
                               speed_margin_mps=0.2)
    up = plain_journey(track, template, 1, 3, "up", 30.0, supplement=0.08)
    down = plain_journey(track, template, 3, 1, "down", 30.0, supplement=0.08)
    return {"up": plan_journey(up, template, settings=SETTINGS),
            "down": plan_journey(down, template, settings=SETTINGS)}
