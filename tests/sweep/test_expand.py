"""Spec -> points: order, crossing, seeded draws, sections, trip time factors, identities."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from metro_ato.io import load_interval, load_train
from metro_ato.planning.problem import PlanningProblem
from metro_ato.sweep.expand import expand, reference_id
from metro_ato.sweep.spec import SpecError, parse_spec
from tests.sweep.conftest import SMALL_TRACK


def test_grid_crossed_with_draws_in_order():
    points = expand(parse_spec(SMALL_TRACK, "small.yaml"))
    assert len(points) == 2 * 2 * 5
    assert [p.index for p in points] == list(range(20))
    combos = [(p.inputs["controller"], p.inputs["delay_s"]) for p in points]
    assert combos[:10] == [("atsmc-dob", 0.5)] * 5 + [("atsmc-dob", 1.0)] * 5
    assert combos[10:] == [("pid", 0.5)] * 5 + [("pid", 1.0)] * 5
    # common random numbers: every grid point meets the same five trains
    draws = [(p.inputs["mass_error_pct"], p.inputs["seed"]) for p in points]
    assert draws[0:5] == draws[5:10] == draws[10:15] == draws[15:20]
    assert len(set(draws[:5])) == 5
    masses = [m for m, _ in draws[:5]]
    assert all(-3.5 <= m <= 3.5 for m in masses) and max(map(abs, masses)) == 3.5  # clipped
    rng = np.random.default_rng(11)  # the spec's seed, fields in the spec's order
    assert masses == list(np.clip(rng.normal(0, 3, 5), -3.5, 3.5))
    assert [s for _, s in draws[:5]] == list(rng.integers(0, 1000, 5))
    # defaults are filled in (the track command's headroom and plant defaults)
    first = points[0].inputs
    assert (first["traction_share"], first["braking_share"], first["speed_margin_mps"]) == \
        (1.0, 0.9, 0.2)
    assert (first["lag_s"], first["dt_s"], first["line"], first["from_stop"],
            first["to_stop"]) == (0.1, 0.01, "qingdao", 0, 1)


def test_ids_are_stable_and_follow_the_inputs():
    spec = parse_spec(SMALL_TRACK, "small.yaml")
    a, b = expand(spec), expand(spec)
    assert [p.point_id for p in a] == [p.point_id for p in b]
    assert len({p.point_id for p in a}) == len(a)
    changed = copy.deepcopy(SMALL_TRACK)
    changed["grid"]["delay_s"] = [0.5, 1.1]
    c = expand(parse_spec(changed, "small.yaml"))
    same = [p.point_id == q.point_id for p, q in zip(a, c)]
    assert same == [p.inputs["delay_s"] == 0.5 for p in a]
    # one plan shared by all points (it does not depend on the plant)
    assert len({reference_id(p.inputs) for p in a}) == 1


def test_cases_ranges_and_linspace():
    spec = parse_spec({"run": "track", "fixed": {"trip_time_s": 150},
                       "grid": {"lag_s": {"from": 0.1, "to": 0.4, "step": 0.1},
                                "delay_s": {"linspace": [0.5, 1.0, 3]}},
                       "cases": [{"controller": "pid"}, {"controller": "stsmc", "dt_s": 0.02}]},
                      "x.yaml")
    points = expand(spec)
    assert len(points) == 4 * 3 * 2
    assert sorted({p.inputs["lag_s"] for p in points}) == [0.1, 0.2, 0.3, 0.4]
    assert sorted({p.inputs["delay_s"] for p in points}) == [0.5, 0.75, 1.0]
    assert {(p.inputs["controller"], p.inputs["dt_s"]) for p in points} == \
        {("pid", 0.01), ("stsmc", 0.02)}
    assert spec.varied == ["lag_s", "delay_s", "controller", "dt_s"]


def test_all_sections_and_trip_time_factor():
    line = "ttobench:CN_Songjiazhuang_Yizhuang"
    train = "ttobench:CN_Beijing_Subway"
    spec = parse_spec({"run": "plan", "fixed": {"line": line, "train": train},
                       "grid": {"section": "all", "trip_time_factor": [1.1, 1.3]}}, "x.yaml")
    points = expand(spec)
    assert len(points) == 13 * 2
    assert [(p.inputs["from_stop"], p.inputs["to_stop"]) for p in points[::2]] == \
        [(k, k + 1) for k in range(13)]
    p = points[7]  # section 3-4, factor 1.3
    assert (p.inputs["from_stop"], p.inputs["trip_time_factor"]) == (3, 1.3)
    minimum = PlanningProblem(load_train(train), load_interval(line, 3, 4),
                              1.0).track.minimum_running_time_s
    assert p.inputs["trip_time_s"] == pytest.approx(1.3 * minimum, abs=1e-3)


def test_the_same_point_twice_is_refused():
    spec = parse_spec({"run": "plan", "fixed": {"trip_time_s": 150},
                       "grid": {"section": ["all", [0, 1]]}}, "x.yaml")
    with pytest.raises(SpecError, match=r"grid.section: point 1 repeats point 0"):
        expand(spec)


def test_plan_and_track_needs_a_plan_reference():
    spec = parse_spec({"run": "plan+track", "fixed": {"trip_time_s": 155,
                                                       "reference": "coast"}}, "x.yaml")
    with pytest.raises(SpecError, match="fixed.reference: a plan.track study tracks its plan"):
        expand(spec)
