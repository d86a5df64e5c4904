"""The energy options --receptivity, --auxiliary-power-kw and --objective of `plan`, `track`,
`journey` and `scripts/run_ato.py`: a bad value exits 2 with one line naming the option, the
value and the allowed range; a good one reaches the JSON's electrical KPIs."""
from __future__ import annotations

import json

import pytest

from metro_ato.cli.main import main as metro_ato_main
from metro_ato.launch.run import main as run_ato_main
from tests.cli.test_bad_cli import assert_one_line_error, run

PLAN = ["plan", "--trip-time", "150", "--json", "x.json"]
TRACK = ["track", "--trip-time", "160", "--controller", "pid", "--json", "x.json"]
JOURNEY = ["journey", "--supplement", "8", "--json", "x.json"]
CASES = [
    (argv + [option, value], [option, f"{value} is not allowed", allowed])
    for argv in (PLAN, TRACK, JOURNEY)
    for option, value, allowed in (
        ("--receptivity", "1.5", "a number in [0, 1]"),
        ("--receptivity", "-0.2", "a number in [0, 1]"),
        ("--receptivity", "nan", "a number in [0, 1]"),
        ("--auxiliary-power-kw", "-5", "a finite number >= 0"),
        ("--auxiliary-power-kw", "inf", "a finite number >= 0"))]


@pytest.mark.parametrize("argv, fragments", CASES,
                         ids=[" ".join([argv[0]] + argv[-2:]) for argv, _ in CASES])
def test_bad_energy_option(argv, fragments, capsys):
    assert_one_line_error(*run(metro_ato_main, argv, capsys), fragments)


@pytest.mark.parametrize("option, value, allowed", [
    ("--receptivity", "2", "a number in [0, 1]"),
    ("--auxiliary-power-kw", "-1", "a finite number >= 0")])
def test_bad_energy_option_of_run_ato(option, value, allowed, capsys):
    assert_one_line_error(*run(run_ato_main, [option, value, "--out", "x"], capsys),
                          [option, f"{value} is not allowed", allowed])


def test_unknown_objective(capsys):
    assert_one_line_error(*run(metro_ato_main, PLAN + ["--objective", "cost"], capsys),
                          ["--objective", "invalid choice: 'cost'", "'net'"])


def test_plan_json_reports_the_meter(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code = metro_ato_main(["plan", "--trip-time", "150", "--method", "cruise", "--objective",
                           "net", "--receptivity", "0.25", "--auxiliary-power-kw", "100",
                           "--json", str(out), "--quiet"])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["objective"] == "net" and data["receptivity"] == 0.25
    assert data["auxiliary_kJ"] == pytest.approx(100.0 * data["running_time_s"])
    # Qingdao's traction chain: 70 % (data/qingdao_l6_train.yaml)
    assert data["electrical_drawn_kJ"] == pytest.approx(data["energy_kJ"] / 0.7)
    assert data["net_electrical_kJ"] == pytest.approx(
        data["electrical_drawn_kJ"] - data["regenerated_kJ"] + data["auxiliary_kJ"])
    assert data["regenerated_kJ"] > 0.0


def test_journey_curves_and_allocation_of_the_net_objective(tmp_path, capsys):
    out = tmp_path / "journey.json"
    code = metro_ato_main(["journey", "--line", "ttobench:CN_Songjiazhuang_Yizhuang", "--train",
                           "ttobench:CN_Beijing_Subway", "--from-stop", "1", "--to-stop", "3",
                           "--supplement", "8", "--method", "cruise", "--objective", "net",
                           "--receptivity", "0.5", "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    assert data["objective"] == "net" and data["receptivity"] == 0.5
    for section in data["sections"]:
        # each section's point on its energy-time curve is its plan's net energy
        assert section["objective_kJ"] == pytest.approx(section["net_electrical_kJ"])
    assert data["objective_kJ"] == pytest.approx(sum(s["net_electrical_kJ"]
                                                     for s in data["sections"]))
    # (cruise plans carry no certified bound: tests/journey/test_net_curves.py has them)
    assert data["regenerated_kJ"] > 0.0 and data["auxiliary_kJ"] == 0.0
