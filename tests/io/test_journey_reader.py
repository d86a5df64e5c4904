"""TTOBench journey files: the bundled ones load; bad ones are rejected with one message naming
the file, the field, the value and what is allowed (the CLI exits 2 with it)."""
import json

import pytest

from metro_ato.cli.main import main
from metro_ato.errors import DataFileError
from metro_ato.io import load_line
from metro_ato.io.journey import bundled_journeys, journey_from_document, load_journey
from tests.conftest import DELETE, mutate

UP = "CN_Songjiazhuang_Yizhuang_Journey_01"
DOWN = "CN_Songjiazhuang_Yizhuang_Journey_02"
DOC = json.load(open(bundled_journeys()[UP]))
VALUES = ["timing points", "values"]


def test_bundled_journeys_load_with_their_stops_windows_and_passing_point():
    assert set(bundled_journeys()) >= {UP, DOWN}
    up = load_journey(UP, min_dwell_s=30.0)
    assert up.direction == "up" and up.line.name == "CN_Songjiazhuang_Yizhuang"
    assert [s.name for s in up.stops] == [f"stop {i}" for i in range(14)]
    assert up.stops[4].arrival.latest_s == 620.0 and up.stops[4].departure.earliest_s == 650.0
    assert up.stops[5].min_dwell_s == 30.0 and up.stops[0].departure.latest_s == 0.0
    (passing,) = up.passing_points
    assert passing.position_m == 14600.0 and passing.min_speed_mps == pytest.approx(30 / 3.6)
    assert (passing.earliest_s, passing.latest_s) == (1192.0, 1212.0)
    down = load_journey(DOWN)
    assert down.direction == "down" and down.line.name.endswith("(reversed)")
    assert down.stops[0].name == "stop 13" and down.stops[-1].name == "stop 0"
    assert down.line.gradient_permille_at(100.0) == -load_line(
        "ttobench:CN_Songjiazhuang_Yizhuang").gradient_permille_at(22728.0 - 100.0)


CASES = [
    ("other-track", ["metadata", "associated track"], "CH_Stadelhofen_Altstetten",
     "metadata.id", "an id starting with the associated track"),
    ("earliest-after-latest", VALUES + [7, 1], 700, "timing points.values[7].earliest_s",
     "an earliest time <= the latest time 620 s"),
    ("positions-decrease", VALUES + [3, 0], 2000.0, "timing points.values[3].position",
     "a position >= 2631 m (timing points ordered by position)"),
    ("position-beyond-line", VALUES + [26, 0], 30000.0, "timing points.values[26].position",
     "a position on the line CN_Songjiazhuang_Yizhuang, [0, 22728] m"),
    ("unknown-unit", ["timing points", "units", "lower speed constraint"], "mph",
     "timing points.units.lower speed constraint", "one of 'km/h', 'm/s'"),
    ("missing-unit", ["timing points", "units", "position"], DELETE,
     "timing points.units.position", "required"),
    ("first-not-stopping", VALUES + [0, 4], 20, "timing points.values[0]",
     "a stopping point (both speed bounds 0): the first timing point"),
    ("passing-at-a-stop", VALUES + [17, 0], 13419.0, "timing points.values[17].position",
     "a new position: only two stopping points"),
    ("speed-bounds-crossed", VALUES + [17, 4], 10, "timing points.values[17].min_speed_mps",
     "a lower speed bound <= the upper bound"),
    ("not-a-number", VALUES + [7, 2], "noon", "timing points.values[7][2]", "a number"),
    ("short-row", VALUES + [7], [8254.0, None, 620], "timing points.values[7]",
     "a list of 5 entries"),
    ("null-position", VALUES + [7, 0], None, "timing points.values[7][0]",
     "a position (it cannot be null)"),
    ("unknown-field", ["timing point"], [], "timing point", "known fields"),
    ("bad-direction", ["metadata", "direction"], "sideways", "metadata.direction",
     "one of 'up', 'down'"),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_journey_is_rejected_with_field_and_allowed(case):
    _, path, value, field, allowed = case
    doc = mutate(DOC, path, value)
    if case[0] == "other-track":   # a self-consistent journey of another track
        doc = mutate(doc, ["metadata", "id"], "CH_Stadelhofen_Altstetten_x")
        field, allowed = "metadata.associated track", "this journey belongs to another track"
    with pytest.raises(DataFileError) as info:
        journey_from_document("bad.json", doc, load_line("ttobench:CN_Songjiazhuang_Yizhuang"))
    message = str(info.value)
    assert message.startswith("bad.json: field '" + field + "'"), message
    assert allowed in message, message


def test_direction_conflict_and_id_rule():
    doc = mutate(DOC, ["metadata", "direction"], "up")
    with pytest.raises(DataFileError, match="the direction asked for .'down'."):
        journey_from_document("j.json", doc, direction="down")
    doc = mutate(DOC, ["metadata", "id"], "Journey_01")
    with pytest.raises(DataFileError, match="an id starting with the associated track"):
        journey_from_document("j.json", doc)


def test_cli_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "j.json"
    bad.write_text(json.dumps(mutate(DOC, VALUES + [7, 1], 700)))
    code = main(["journey", "--journey", str(bad), "--train", "ttobench:CN_Beijing_Subway",
                 "--json", str(tmp_path / "out.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "timing points.values[7].earliest_s" in err[0]
    code = main(["journey", "--journey", "CN_Songjiazhuang_Yizhuang_Journey_1",
                 "--json", str(tmp_path / "out.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "did you mean 'CN_Songjiazhuang_Yizhuang_Journey_01'" in err[-1]
