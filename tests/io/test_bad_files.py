"""Malformed line and train files: each is rejected with one message naming the file, the
field, the bad value and what is allowed; the CLI exits 2 with it, never a traceback (the CLI
runs in-process: tests/io/test_catalog.py runs the entry point as a process)."""
import json

import pytest
import yaml

from metro_ato.cli.main import main
from metro_ato.errors import DataFileError
from metro_ato.io import DEFAULT_LINE, DEFAULT_TRAIN, load_interval, load_line, load_train
from tests.conftest import DELETE, TTOBENCH, mutate

LINE = yaml.safe_load(open(DEFAULT_LINE))
TRAIN = yaml.safe_load(open(DEFAULT_TRAIN))
TRACK_JSON = json.load(open(TTOBENCH / "tracks" / "CH_Stadelhofen_Altstetten.json"))
TRAIN_JSON = json.load(open(TTOBENCH / "trains" / "CH_Stadler_FLIRT_TPF.json"))


# (id, base document, path, new value, field named in the message, text of what is allowed)
LINE_CASES = [
    ("positions-not-increasing", LINE, ["gradients", 1, "to"], 50,
     "gradients[1].to", "positions must increase"),
    ("gap", LINE, ["gradients", 2, "from"], 380, "gradients[2].from", "a gap"),
    ("overlap", LINE, ["speed_limits", 1, "from"], 150, "speed_limits[1].from", "an overlap"),
    ("sections-short-of-length", LINE, ["speed_limits", 3, "to"], 2030,
     "speed_limits[3].to", "sections must cover it"),
    ("zero-length", LINE, ["length"], 0, "length", "> 0"),
    ("negative-length", LINE, ["length"], -5, "length", "> 0"),
    ("nan-gradient", LINE, ["gradients", 2, "value"], float("nan"), "gradients[2].value",
     "finite"),
    ("infinite-limit", LINE, ["speed_limits", 0, "value"], float("inf"),
     "speed_limits[0].value", "finite"),
    ("limit-zero", LINE, ["speed_limits", 2, "value"], 0, "speed_limits[2].value",
     "a speed limit > 0"),
    ("limit-negative", LINE, ["speed_limits", 2, "value"], -70, "speed_limits[2].value",
     "a speed limit > 0"),
    ("gradient-too-steep", LINE, ["gradients", 3, "value"], 120, "gradients[3].value",
     "within +-100 per mille"),
    ("unknown-unit", LINE, ["units", "speed"], "mph", "units.speed", "'km/h'"),
    ("missing-unit", LINE, ["units", "gradient"], DELETE, "units.gradient", "required"),
    ("missing-required", LINE, ["speed_limits"], DELETE, "speed_limits", "required"),
    ("unknown-field", LINE, ["speed_limit"], [], "speed_limit", "known fields"),
    ("station-out-of-range", LINE, ["stations", 1, "position"], 2100, "stations[1].position",
     "within the line"),
    ("stations-not-increasing", LINE, ["stations", 1, "position"], 0, "stations[1].position",
     "increasing order"),
    ("string-number", LINE, ["gradients", 0, "to"], "ninety-seven", "gradients[0].to",
     "a number"),
    ("wrong-format", LINE, ["format"], "metro_ato.line/9", "format", "metro_ato.line/1"),
]

TRAIN_CASES = [
    ("zero-mass", TRAIN, ["mass"], 0, "mass", "> 0"),
    ("negative-length", TRAIN, ["length"], -120, "length", "> 0"),
    ("nan-mass", TRAIN, ["mass"], float("nan"), "mass", "finite"),
    ("unknown-mass-unit", TRAIN, ["units", "mass"], "lb", "units.mass", "'t'"),
    ("missing-force-unit", TRAIN, ["units", "force"], DELETE, "units.force", "required"),
    ("negative-envelope", TRAIN, ["traction", "pieces", 1, "coefficients"], [-10],
     "traction", "negative"),
    ("envelope-short-of-top-speed", TRAIN, ["braking", "pieces", 1, "to"], 85, "braking",
     "defined up to"),
    ("envelope-gap", TRAIN, ["traction", "pieces", 1, "from"], 55,
     "traction.pieces[1].from", "no gaps or overlaps"),
    ("unknown-envelope-type", TRAIN, ["braking", "type"], "spline", "braking.type",
     "'piecewise_polynomial'"),
    ("negative-davis", TRAIN, ["davis", "r3"], -0.001, "davis.r3", ">= 0"),
    ("unknown-davis-term", TRAIN, ["davis", "r4"], 1.0, "davis.r4", "known fields"),
    ("rotary-mass-too-large", TRAIN, ["rotary_mass_factor"], 1.5, "rotary_mass_factor",
     "<= 0.99"),
    ("missing-emergency-time-unit", TRAIN, ["units", "time"], DELETE, "units",
     "'time: s'"),
]

JSON_CASES = [
    ("tto-stops-not-increasing", TRACK_JSON, ["stops", "values", 2], 1000.0,
     "stops.values[2]", "strictly increasing"),
    ("tto-limit-unit", TRACK_JSON, ["speed limits", "units", "velocity"], "mph",
     "speed limits.units.velocity", "'km/h'"),
    ("tto-limit-beyond-track", TRACK_JSON, ["speed limits", "values", 3, 0], 6000.0,
     "speed limits.values[3][0]", "< the track length"),
    ("tto-gradient-steep", TRACK_JSON, ["gradients", "values", 5, 1], -150.0,
     "gradients.values[5][1]", "within +-100 per mille"),
    ("tto-missing-stops", TRACK_JSON, ["stops"], DELETE, "stops", "required"),
    ("tto-train-mass-unit", TRAIN_JSON, ["mass", "unit"], "lbs", "mass.unit", "'kg'"),
    ("tto-train-negative-power", TRAIN_JSON, ["max traction power", "value"], -1.0,
     "max traction power.value", "> 0"),
    ("tto-train-unknown-field", TRAIN_JSON, ["max jerk"], {"unit": "m/s^3", "value": 1},
     "max jerk", "known fields"),
]


def write(tmp_path, name, doc, suffix):
    path = tmp_path / f"{name}{suffix}"
    text = json.dumps(doc) if suffix == ".json" else yaml.safe_dump(doc, sort_keys=False)
    path.write_text(text)
    return str(path)


def loader_for(doc):
    if doc is LINE or doc is TRACK_JSON:
        return load_line
    return load_train


ALL = LINE_CASES + TRAIN_CASES + JSON_CASES


def test_there_are_at_least_twenty_cases():
    assert len(ALL) >= 20


@pytest.mark.parametrize("case", ALL, ids=[c[0] for c in ALL])
def test_malformed_file_is_rejected_with_a_clear_message(tmp_path, case):
    name, base, path, value, field, allowed = case
    suffix = ".json" if base in (TRACK_JSON, TRAIN_JSON) else ".yaml"
    file = write(tmp_path, name, mutate(base, path, value), suffix)
    with pytest.raises(DataFileError) as err:
        loader_for(base)(file)
    message = str(err.value)
    assert message.startswith(file + ":"), message
    assert f"'{field}'" in message, message
    assert allowed in message, message
    assert "not allowed" in message


def test_the_unmodified_documents_load(tmp_path):
    assert load_line(write(tmp_path, "line", LINE, ".yaml")).length_m == 2045
    assert load_train(write(tmp_path, "train", TRAIN, ".yaml")).mass_kg == 339_600
    assert load_line(write(tmp_path, "track", TRACK_JSON, ".json")).length_m == 5790


@pytest.mark.parametrize("text, suffix, fragment", [
    ("gradients: [1, 2\n", ".yaml", "invalid YAML"),
    ('{"stops": ', ".json", "invalid JSON"),
    ("- just\n- a list\n", ".yaml", "a mapping of fields"),
    ("x", ".txt", ".yaml/.yml project file or a .json TTOBench file"),
])
def test_unparsable_files(tmp_path, text, suffix, fragment):
    path = tmp_path / f"bad{suffix}"
    path.write_text(text)
    with pytest.raises(DataFileError, match=fragment):
        load_line(str(path))


def test_missing_file():
    with pytest.raises(DataFileError, match="an existing, readable file"):
        load_train("/nonexistent/train.yaml")


def test_stops_out_of_range():
    track = str(TTOBENCH / "tracks" / "CH_Stadelhofen_Altstetten.json")
    with pytest.raises(DataFileError, match=r"0 <= from < to <= 3 \(the file has 4 stops\)"):
        load_interval(track, 2, 7)
    with pytest.raises(DataFileError, match="stops"):
        load_interval(track, 2, 1)


@pytest.mark.parametrize("case", [LINE_CASES[1], TRAIN_CASES[0], JSON_CASES[0]],
                         ids=lambda c: c[0])
def test_cli_exits_2_with_the_message_and_no_traceback(tmp_path, case, capsys):
    name, base, path, value, field, allowed = case
    suffix = ".json" if base in (TRACK_JSON, TRAIN_JSON) else ".yaml"
    file = write(tmp_path, name, mutate(base, path, value), suffix)
    flag = "--line" if base in (LINE, TRACK_JSON) else "--train"
    assert main(["line", flag, file]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert file in err and field in err and allowed in err
