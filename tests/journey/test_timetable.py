"""Plain timetables: the total from a supplement or a journey time, stops in either direction,
and bad requests with the amount they miss by."""
import pytest

from metro_ato.errors import InfeasibleError, ParameterError
from metro_ato.journey.timetable import min_running_time_s, plain_journey


def test_supplement_sets_the_terminus_time(track, template):
    journey = plain_journey(track, template, 1, 3, "up", [20.0], supplement=0.08)
    fastest = sum(min_running_time_s(template, line) for line in journey.section_lines)
    end = journey.stops[-1].arrival
    assert end.earliest_s == end.latest_s == pytest.approx(1.08 * fastest + 20.0)
    assert [s.name for s in journey.stops] == ["stop 1", "stop 2", "stop 3"]
    assert journey.stops[1].min_dwell_s == 20.0
    assert [line.length_m for line in journey.section_lines] == [1275.0, 2366.0]


def test_down_runs_on_the_reversed_track(track, template):
    journey = plain_journey(track, template, 3, 1, "down", 30.0, journey_time_s=400.0)
    assert [s.name for s in journey.stops] == ["stop 3", "stop 2", "stop 1"]
    assert journey.line.name.endswith("(reversed)")
    assert journey.stops[0].position_m == pytest.approx(track.length_m - 6272.0)
    assert journey.section_lines[0].gradient_permille_at(1.0) == \
        -track.gradient_permille_at(6272.0 - 1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(from_stop=3, to_stop=1, direction="up", supplement=0.08),
     "--direction = 'up'.*down: stop 3 -> 1 runs down the track"),
    (dict(from_stop=1, to_stop=30, supplement=0.08), "--to-stop = 30.*in \\[0, 13\\]"),
    (dict(from_stop=2, to_stop=2, supplement=0.08), "a stop other than --from-stop 2"),
    (dict(from_stop=1, to_stop=3, dwell_s=[30.0, 30.0], supplement=0.08),
     "one dwell or 1 \\(one per intermediate stop\\)"),
    (dict(from_stop=1, to_stop=3), "exactly one of the two"),
])
def test_bad_requests_are_rejected(track, template, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        plain_journey(track, template, **kwargs)


def test_journey_time_below_the_fastest_says_by_how_much(track, template):
    with pytest.raises(InfeasibleError, match=r"--journey-time 200 s is \d+\.\d\d s shorter "
                       r"than the fastest run over stops 1\..3"):
        plain_journey(track, template, 1, 3, "up", 30.0, journey_time_s=200.0)
