"""Sections run down are named by the line file's stop indices: "down j+1->j" is the stored
section j -> j+1 run the other way."""
from __future__ import annotations

import pytest

from metro_ato.sweep.scenario import interval, section_label, stop_count

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"


def test_a_section_run_down_is_named_by_the_stored_stops_it_runs_between():
    stops = stop_count(YIZHUANG, "down")
    assert stops == stop_count(YIZHUANG, "up") == 14
    for i in (0, 5, stops - 2):
        label = section_label("down", i, stops)
        first, second = (int(x) for x in label.removeprefix("down ").split("->"))
        assert first == second + 1
        down = interval(YIZHUANG, i, i + 1, "down")
        up = interval(YIZHUANG, second, first, "up")
        assert down.length_m == pytest.approx(up.length_m)
        assert float(down.gradient_permille_at(1.0)) == pytest.approx(
            -float(up.gradient_permille_at(up.length_m - 1.0)))
    assert section_label("up", 3, stops) == "3->4"
