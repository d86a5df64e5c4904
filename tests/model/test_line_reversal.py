"""Line.reversed (a track run the other way) and Line.between (a part of it)."""
import math

import numpy as np
import pytest

from metro_ato.errors import ParameterError
from metro_ato.io import load_line, load_train
from metro_ato.journey.timetable import min_running_time_s
from metro_ato.model.line import CurveSection, Line, PiecewiseConstant, Station, Tunnel
from metro_ato.planning import PlanningProblem

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"


def synthetic() -> Line:
    return Line("synthetic", 1000.3,
                PiecewiseConstant((0.0, 120.7, 555.1), (3.5, -12.25, 0.0)),
                PiecewiseConstant((0.0, 300.2), (15.0, 22.0)),
                (Station("A", 0.0), Station("B", 420.4), Station("C", 1000.3)),
                curves=(CurveSection(100.1, 250.6, math.inf, 400.0),
                        CurveSection(250.6, 380.0, 400.0, 400.0)),
                tunnels=(Tunnel(50.5, 300.25, 40.0),))


def test_reversing_twice_gives_the_original():
    line = load_line(YIZHUANG)
    assert line.reversed().reversed() == line   # integer positions: exact
    other = synthetic()
    back = other.reversed().reversed()
    assert back.name == other.name
    np.testing.assert_allclose(back.gradients_permille.starts_m, other.gradients_permille.starts_m,
                               atol=1e-9)
    assert back.gradients_permille.values == other.gradients_permille.values
    assert [(c.radius_start_m, c.radius_end_m) for c in back.curves] == \
        [(c.radius_start_m, c.radius_end_m) for c in other.curves]


def test_reversed_line_mirrors_every_profile():
    line = synthetic()
    down = line.reversed()
    s = np.linspace(0.5, line.length_m - 0.5, 501)
    mirror = line.length_m - s
    np.testing.assert_array_equal(down.gradient_permille_at(mirror), -line.gradient_permille_at(s))
    np.testing.assert_array_equal(down.speed_limit_mps_at(mirror), line.speed_limit_mps_at(s))
    np.testing.assert_allclose(down.curvature_per_m_at(mirror), line.curvature_per_m_at(s),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(np.isnan(down.tunnel_cross_section_m2_at(mirror)),
                                  np.isnan(line.tunnel_cross_section_m2_at(s)))
    assert [st.name for st in down.stations] == ["C", "B", "A"]
    assert [st.position_m for st in down.stations] == pytest.approx([0.0, 579.9, 1000.3])
    assert down.climb_m == pytest.approx(-line.climb_m)
    assert down.curves[0].radius_start_m == -400.0   # the hand flips


def test_minimum_running_time_differs_by_direction_where_gradients_do():
    train = load_train("ttobench:CN_Beijing_Subway")
    track = load_line(YIZHUANG)
    template = PlanningProblem(train, track.interval(0, 1), 1.0)
    up = min_running_time_s(template, track.interval(2, 3))          # 20-24 per mille down
    down_line = track.reversed()
    n = len(track.stations)
    down = min_running_time_s(template, down_line.interval(n - 1 - 3, n - 1 - 2))
    assert abs(up - down) > 0.5
    # a level line with a symmetric limit profile runs equally fast both ways
    level = Line("level", 2000.0, PiecewiseConstant((0.0,), (0.0,)),
                 PiecewiseConstant((0.0, 500.0, 1500.0), (15.0, 20.0, 15.0)),
                 (Station("A", 0.0), Station("B", 2000.0)))
    assert min_running_time_s(template, level) == pytest.approx(
        min_running_time_s(template, level.reversed()), abs=1e-6)


def test_between_cuts_a_clothoid_at_its_curvature_there():
    line = synthetic()
    part = line.between(175.35, 700.0, "x", "y")
    s = np.linspace(0.0, part.length_m - 1e-6, 301)
    np.testing.assert_allclose(part.curvature_per_m_at(s), line.curvature_per_m_at(s + 175.35),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(part.gradient_permille_at(s),
                                  line.gradient_permille_at(s + 175.35))
    assert [st.name for st in part.stations] == ["x", "y"]
    assert part.interval(0, 1) == part.between(0.0, part.length_m, "x", "y")
    with pytest.raises(ParameterError, match="start_m/end_m"):
        line.between(500.0, 400.0)
