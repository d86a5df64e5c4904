"""Malformed line and train files beyond tests/io/test_bad_files.py: numbers no float
can hold, over-long integers, deep nesting, 'infinity' where it means nothing, absurd sizes.
Each is a DataFileError naming the file, the field, the value and what is allowed."""
from __future__ import annotations

import json

import pytest
import yaml

from metro_ato.errors import DataFileError
from metro_ato.io import DEFAULT_LINE, DEFAULT_TRAIN, load_line, load_train
from tests.conftest import TTOBENCH, mutate

LINE = open(DEFAULT_LINE).read()
TRAIN = open(DEFAULT_TRAIN).read()
TRACK_JSON = json.load(open(TTOBENCH / "tracks" / "CH_Stadelhofen_Altstetten.json"))
TRAIN_JSON = json.load(open(TTOBENCH / "trains" / "CH_Stadler_FLIRT_TPF.json"))


def edited(doc, path, value):
    return json.dumps(mutate(doc, path, value))


TUNNELS = {"units": {"position": "m", "length": "m", "cross section": "m^2"},
           "values": [[100.0, 200.0, "infinity"]]}

# (id, loader, suffix, file text, field named, what is allowed)
CASES = [
    ("integer-beyond-float", load_line, ".yaml",
     LINE.replace("length: 2045", "length: 1" + "0" * 400),
     "length", "<an integer of 401 digits> is not allowed: expected a finite number"),
    ("integer-of-5000-digits", load_line, ".yaml",
     LINE.replace("length: 2045", "length: " + "7" * 5000),
     "<document>", "numbers of at most 4300 digits"),
    ("json-integer-of-5000-digits", load_train, ".json", '{"mass": ' + "7" * 5000 + "}",
     "<document>", "numbers of at most 4300 digits"),
    ("yaml-nested-too-deeply", load_line, ".yaml", "a: " + "[" * 1000 + "]" * 1000,
     "<document>", "nested at most a few hundred levels"),
    ("json-nested-too-deeply", load_line, ".json", "[" * 100_000 + "]" * 100_000,
     "<document>", "nested at most a few hundred levels"),
    ("long-integer-as-name", load_line, ".yaml", LINE.replace("name: Qingdao Metro Line 6",
                                                           "name: " + "9" * 100),
     "name", "<an integer of 100 digits> is not allowed: expected a non-empty string"),
    ("yaml-error-is-one-line", load_line, ".yaml", "name: x\n  length: [1,\n",
     "<line 2, column 9>", "valid YAML"),
    ("line-longer-than-200-km", load_line, ".yaml", LINE.replace("length: 2045", "length: 2.5e+5"),
     "length", "a line of at most 200000 m"),
    ("exponent-yaml-reads-as-text", load_line, ".yaml", LINE.replace("length: 2045",
                                                                     "length: 2.045e3"),
     "length", "'2.045e3' is not allowed: expected a number (YAML reads 1e5 as text"),
    ("track-longer-than-200-km", load_line, ".json",
     edited(TRACK_JSON, ["stops", "values", 3], 1e12), "stops.values[3]",
     "a track of at most 200000 m"),
    ("tto-infinite-speed-limit", load_line, ".json",
     edited(TRACK_JSON, ["speed limits", "values", 1, 1], "infinity"),
     "speed limits.values[1][1]", "a finite number"),
    ("tto-infinite-tunnel-section", load_line, ".json",
     json.dumps(dict(TRACK_JSON, tunnels=TUNNELS)), "tunnels.values[0][2]", "a finite number"),
    ("tto-infinite-tunnel-coefficient", load_train, ".json",
     edited(TRAIN_JSON, ["tunnel resistance", "values", 0, 1], "inf"),
     "tunnel resistance.values[0][1]", "a finite number"),
    ("tto-negative-tunnel-coefficient", load_train, ".json",
     edited(TRAIN_JSON, ["tunnel resistance", "values", 0, 1], -0.5),
     "tunnel resistance.values[0]", "a coefficient >= 0"),
    ("tto-empty-emergency-brake-table", load_train, ".json",
     edited(TRAIN_JSON, ["ETCS braking data", "A_brake_emergency", "values"], []),
     "ETCS braking data.A_brake_emergency.values", "at least one [velocity, deceleration] row"),
    ("tto-infinite-emergency-deceleration", load_train, ".json",
     edited(TRAIN_JSON, ["ETCS braking data", "A_brake_emergency", "values", 0, 1], "inf"),
     "A_brake_emergency.values[0][1]", "a finite number"),
    ("tto-top-speed-absurd", load_train, ".json", edited(TRAIN_JSON, ["max speed", "value"], 1e300),
     "max speed.value", "a top speed of at most 200 m/s (720 km/h)"),
    ("tto-mass-a-gram", load_train, ".json", edited(TRAIN_JSON, ["mass", "value"], 1e-3),
     "mass.value", "a mass of at least 1000 kg"),
    ("top-speed-absurd", load_train, ".yaml",
     TRAIN.replace("\nmax_speed: ", "\nmax_speed: 9.0e+9 #"),
     "max_speed", "a top speed of at most 200 m/s"),
]


@pytest.mark.parametrize("name, loader, suffix, text, field, allowed", CASES,
                         ids=[c[0] for c in CASES])
def test_malformed_file_gives_one_clear_line(tmp_path, name, loader, suffix, text, field, allowed):
    path = tmp_path / f"{name}{suffix}"
    path.write_text(text)
    try:
        result = loader(str(path))
    except DataFileError as exc:
        message = str(exc)
    else:
        pytest.fail(f"accepted: {result}")
    assert message.startswith(f"{path}: field '"), message
    assert field in message and allowed in message and "\n" not in message, message


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(LINE.replace("Qingdao", "Q\xefngdao").encode("latin-1"))
    with pytest.raises(DataFileError, match="a UTF-8 text file"):
        load_line(str(path))


def test_the_bounds_leave_the_real_data_alone():
    for track in (TTOBENCH / "tracks").glob("*.json"):
        assert load_line(str(track)).length_m <= 200_000
    for train in (TTOBENCH / "trains").glob("*.json"):
        assert load_train(str(train)).max_speed_mps <= 200
    assert load_train().max_speed_mps == yaml.safe_load(TRAIN)["max_speed"] / 3.6 < 200
