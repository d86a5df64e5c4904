"""`python -m metro_ato journey`: a small run writes the plan and the plot; bad arguments and
journeys exit 2 with one line naming what is wrong (before any planning)."""
import json

import pytest

from metro_ato.cli.main import main
from metro_ato.io.journey import bundled_journeys
from tests.conftest import mutate

YIZHUANG = ["--line", "ttobench:CN_Songjiazhuang_Yizhuang", "--train",
            "ttobench:CN_Beijing_Subway"]


def test_a_small_journey_writes_its_plan(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code = main(["journey", *YIZHUANG, "--from-stop", "1", "--to-stop", "3", "--dwell", "25",
                 "--supplement", "8%", "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    plan = json.loads(out.read_text())
    assert [s["from_stop"] for s in plan["sections"]] == ["stop 1", "stop 2"]
    for key in ("from_stop", "to_stop", "length_m", "min_time_s", "allocated_time_s",
                "energy_kJ", "lower_bound_kJ"):
        assert all(key in s for s in plan["sections"])
    assert plan["energy_kJ"] == pytest.approx(sum(s["energy_kJ"] for s in plan["sections"]))
    assert plan["lower_bound_kJ"] <= plan["energy_kJ"]
    stops = plan["stops"]
    assert stops[1]["dwell_s"] >= 25.0 - 1e-6 and stops[0]["arrival_s"] is None
    assert set(plan["comparison"]) == {"optimal"}
    profile = plan["profile"]
    assert len(profile["t_s"]) == len(profile["s_m"]) == len(profile["v_mps"])
    assert profile["s_m"][-1] == pytest.approx(6272.0)


def test_the_plot_compares_the_allocations(tmp_path, capsys):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    code = main(["journey", *YIZHUANG, "--from-stop", "2", "--to-stop", "1", "--direction",
                 "down", "--journey-time", "92", "--allocation", "uniform", "--json", str(out),
                 "--plot", str(png)])
    assert code == 0, capsys.readouterr().err
    plan = json.loads(out.read_text())
    assert png.stat().st_size > 10_000
    assert set(plan["comparison"]) == {"optimal", "proportional", "uniform"}
    assert plan["direction"] == "down" and plan["allocation"] == "uniform"
    assert plan["journey_time_s"] <= 92.0 + 1e-6


def test_any_planner_method_plans_the_curves(tmp_path, capsys):
    out = tmp_path / "cruise.json"
    code = main(["journey", *YIZHUANG, "--from-stop", "1", "--to-stop", "3", "--supplement",
                 "8", "--method", "cruise", "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    plan = json.loads(out.read_text())
    assert plan["method"] == "cruise" and plan["lower_bound_kJ"] is None
    assert plan["journey_time_s"] == pytest.approx(plan["stops"][-1]["arrival_s"])


@pytest.fixture(scope="module")
def bad_journey(tmp_path_factory):
    doc = json.load(open(bundled_journeys()["CN_Songjiazhuang_Yizhuang_Journey_01"]))
    path = tmp_path_factory.mktemp("journeys") / "early.json"
    path.write_text(json.dumps(mutate(doc, ["timing points", "values", 7, 2], 400)))
    return str(path)


CASES = [
    ("supplement-with-journey", ["--journey", "CN_Songjiazhuang_Yizhuang_Journey_01",
                                 "--supplement", "8"], ["--supplement is not allowed with "
                                                        "--journey"]),
    ("no-total", [*YIZHUANG], ["give the total time: --supplement P"]),
    ("supplement-text", [*YIZHUANG, "--supplement", "eight"], ["'eight' is not a percentage"]),
    ("supplement-huge", [*YIZHUANG, "--supplement", "300%"], ["a supplement in [0, 200] %"]),
    ("both-totals", [*YIZHUANG, "--supplement", "8", "--journey-time", "900"],
     ["not allowed with argument --supplement"]),
    ("direction", [*YIZHUANG, "--from-stop", "3", "--to-stop", "1", "--supplement", "8"],
     ["--direction = 'up'", "down: stop 3 -> 1 runs down the track"]),
    ("stop-range", [*YIZHUANG, "--to-stop", "14", "--supplement", "8"],
     ["--to-stop = 14", "[0, 13]"]),
    ("dwell-negative", [*YIZHUANG, "--dwell", "-5", "--supplement", "8"],
     ["-5 is not allowed: expected a dwell in [0, 3600] s"]),
    ("dwell-list-length", [*YIZHUANG, "--from-stop", "1", "--to-stop", "4", "--dwell", "30,x",
                           "--supplement", "8"], ["'x' is not a number of seconds"]),
    ("journey-time-short", [*YIZHUANG, "--from-stop", "1", "--to-stop", "3",
                            "--journey-time", "200"],
     ["--journey-time 200 s is", "s shorter than the fastest run over stops 1..3"]),
    ("unknown-allocation", [*YIZHUANG, "--allocation", "equal", "--supplement", "8"],
     ["invalid choice: 'equal'"]),
    ("unknown-method", [*YIZHUANG, "--method", "optimum", "--supplement", "8"],
     ["unknown method 'optimum'", "did you mean 'optimal'"]),
    ("journey-other-track", ["--journey", "CN_Songjiazhuang_Yizhuang_Journey_01", "--line",
                             "ttobench:CH_Stadelhofen_Altstetten"],
     ["field 'metadata.associated track'", "belongs to another track"]),
    ("journey-direction", ["--journey", "CN_Songjiazhuang_Yizhuang_Journey_02", "--direction",
                           "up"], ["field 'metadata.direction'", "the direction asked for"]),
    ("window-unreachable", ["--journey", "{bad}", "--train", "ttobench:CN_Beijing_Subway"],
     ["arrival at stop 4 (8254 m) has latest time 400 s,", "s earlier than the fastest run "
      "reaches it"]),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_arguments_exit_2_with_one_line(case, tmp_path, capsys, bad_journey):
    _, argv, fragments = case
    argv = [a.replace("{bad}", bad_journey) for a in argv]
    try:
        code = main(["journey", *argv, "--json", str(tmp_path / "out.json")])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: ")
    for fragment in fragments:
        assert fragment in last, last
    assert not (tmp_path / "out.json").exists()
