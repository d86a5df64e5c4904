"""Closed-loop tracking targets (Table 8) on the 153 s reference (tolerances = the targets)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from metro_ato.cli.main import main
from metro_ato.control import make_controller, run_closed_loop
from metro_ato.plant import PlantParams, TrainPlant


def track(scenario, profile, name, delay, lag, **plant_kwargs):
    vehicle, line, limits = scenario
    plant = TrainPlant(vehicle, line, PlantParams(delay_s=delay, lag_s=lag, **plant_kwargs),
                       np.random.default_rng(11))
    ctrl = make_controller(name, delay, lag, envelope=plant.nominal_tables)
    return run_closed_loop(profile, ctrl, plant, limit=limits.safety)


@pytest.mark.parametrize("delay, lag", [(0.5, 0.1), (1.2, 0.4)])
def test_atsmc_dob_meets_the_targets(scenario, reference_153, delay, lag):
    r = track(scenario, reference_153, "atsmc-dob", delay, lag)
    k = r.kpis
    assert r.stopped
    assert k.avg_speed_error_mps <= 0.05
    assert abs(k.stop_error_m) <= 0.1
    assert abs(k.arrival_time_error_s) <= 0.5
    assert r.energy_excess_pct <= 1.0
    assert k.avg_jerk_mps3 <= 0.04
    assert k.min_safety_margin_mps > 0.0  # never above the safety limit


def test_atsmc_dob_beats_pid_and_stsmc_on_speed_error_with_a_long_delay(scenario,
                                                                        reference_153):
    errors = {name: track(scenario, reference_153, name, 1.0, 0.3).kpis.avg_speed_error_mps
              for name in ("atsmc-dob", "stsmc", "pid")}
    assert errors["atsmc-dob"] < errors["stsmc"] and errors["atsmc-dob"] < errors["pid"]


def test_observer_rejects_a_resistance_error(scenario, reference_153):
    """+20 % Davis resistance is unknown to the controller: the DOB absorbs it."""
    r = track(scenario, reference_153, "atsmc-dob", 0.8, 0.2, resistance_error_pct=20.0)
    assert r.stopped and r.kpis.avg_speed_error_mps <= 0.05 and abs(r.kpis.stop_error_m) <= 0.1


def test_track_cli_writes_the_json(tmp_path, capsys):
    out = tmp_path / "run.json"
    code = main(["track", "--trip-time", "153", "--controller", "stsmc", "--delay", "0.5",
                 "--lag", "0.1", "--json", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    for key in ("controller", "arrival_time_error_s", "energy_kJ", "avg_jerk_mps3",
                "avg_speed_error_mps", "max_speed_error_mps", "stop_error_m"):
        assert isinstance(data[key], (int, float, str)), key
    assert data["controller"] == "stsmc"
    n = len(data["t_s"])
    assert n > 15000 and all(len(data[k]) == n for k in ("s_m", "v_mps", "v_ref_mps",
                                                          "a_cmd_mps2"))


def exit_code(argv) -> int:
    """main()'s return code, or argparse's exit code."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize("argv, text", [
    (["--trip-time", "153", "--controller", "pid", "--lag", "0"], "--lag: 0 is not allowed"),
    (["--trip-time", "153", "--controller", "pid", "--delay", "nan"], "--delay"),
    (["--trip-time", "100", "--controller", "pid"], "below the minimum running time"),
    (["--trip-time", "140", "--controller", "pid", "--coast-reference"], "too short"),
    (["--trip-time", "153", "--controller", "pdi"], "invalid choice: 'pdi'"),
    (["--controller", "pid"], "one of the arguments --profile --trip-time is required"),
    (["--profile", "/no/such.json", "--controller", "pid"], "cannot read /no/such.json"),
    (["--trip-time", "153", "--controller", "pid", "--mass-error", "300"], "--mass-error"),
])
def test_track_cli_bad_input_exits_2(tmp_path, capsys, argv, text):
    assert exit_code(["track", *argv, "--json", str(tmp_path / "x.json")]) == 2
    assert text in capsys.readouterr().err


def test_track_cli_rejects_a_bad_profile_file(tmp_path, capsys):
    bad = tmp_path / "plan.json"
    bad.write_text(json.dumps({"t_s": [0, 1], "s_m": [0, 1], "v_mps": [0, 1]}))
    assert main(["track", "--profile", str(bad), "--controller", "pid",
                 "--json", str(tmp_path / "x.json")]) == 2
    assert "missing a_mps2, mode" in capsys.readouterr().err
