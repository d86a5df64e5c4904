"""Bad input gets a clear error naming the field, the value and what is allowed."""
from __future__ import annotations

import json

import numpy as np
import pytest

from metro_ato.cli.main import main
from metro_ato.errors import InfeasibleError, ParameterError
from metro_ato.planning import PlanningProblem, plan
from metro_ato.profile import SpeedProfile


def test_trip_time_below_minimum_states_the_minimum(qingdao):
    vehicle, line, _ = qingdao
    problem = PlanningProblem(vehicle, line, 141.0)
    with pytest.raises(InfeasibleError, match=r"minimum running time 144\.\d\d s"):
        plan(problem, "rr-abc", rng=np.random.default_rng(1))


def test_unknown_method_lists_the_valid_ones(problem_150):
    with pytest.raises(ParameterError, match="rr-abc, abc, ga, cruise, optimal.*did you mean "
                                             "'rr-abc'"):
        plan(problem_150, "rrabc", rng=np.random.default_rng(1))


@pytest.mark.parametrize("budget", [0, -5, 2.5, "100"])
def test_budget_must_be_a_positive_integer(problem_150, budget):
    with pytest.raises(ParameterError, match="budget"):
        plan(problem_150, "abc", rng=np.random.default_rng(1), budget=budget)


def test_randomness_is_injected_and_options_checked(problem_150):
    with pytest.raises(ParameterError, match="rng"):
        plan(problem_150, "rr-abc")
    with pytest.raises(ParameterError, match="options"):
        plan(problem_150, "ga", rng=np.random.default_rng(1), colony=3)
    with pytest.raises(ParameterError, match="options"):
        plan(problem_150, "cruise", speed=3)
    with pytest.raises(ParameterError, match="options of optimal: levels"):
        plan(problem_150, "optimal", grid=3)


def test_problem_fields_are_validated(qingdao):
    vehicle, line, _ = qingdao
    with pytest.raises(ParameterError, match="speed_limit.*safety or line"):
        PlanningProblem(vehicle, line, 150.0, speed_limit="ebi")
    with pytest.raises(ParameterError, match="trip_time_s"):
        PlanningProblem(vehicle, line, float("nan"))


@pytest.mark.parametrize("argv, message", [
    (["--trip-time", "141"], "minimum running time 144."),
    (["--trip-time", "150", "--method", "rrabc"], "did you mean 'rr-abc'"),
    (["--trip-time", "150", "--budget", "0"], "positive integer"),
    (["--trip-time", "150", "--seed", "x"], "not an integer"),
    (["--trip-time", "-3"], "expected a finite number > 0"),
])
def test_cli_rejects_bad_input_with_exit_2(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        code = main(["plan", *argv, "--json", str(tmp_path / "p.json")])
        raise SystemExit(code)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_cli_writes_a_profile_the_controller_can_read(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code = main(["plan", "--trip-time", "150", "--method", "ga", "--budget", "300", "--seed",
                 "3", "--json", str(out), "--plot", str(tmp_path / "plan.png")])
    assert code == 0
    printed = capsys.readouterr().out
    assert "iteration" in printed and "best fitness" in printed
    data = json.loads(out.read_text())
    for key in ("method", "trip_time_s", "running_time_s", "energy_kJ", "avg_jerk_mps3",
                "evaluations", "wall_time_s"):
        assert key in data, key
    assert data["method"] == "ga" and data["evaluations"] == 300
    assert len({len(data[k]) for k in ("s_m", "t_s", "v_mps", "a_mps2", "mode")}) == 1
    profile = SpeedProfile.from_arrays(data)
    assert profile.running_time_s == pytest.approx(data["running_time_s"])
    assert (tmp_path / "plan.png").stat().st_size > 10_000


def test_cli_optimal_reports_its_bound(tmp_path):
    out = tmp_path / "opt.json"
    assert main(["plan", "--trip-time", "150", "--method", "optimal", "--json", str(out),
                 "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["lower_bound_kJ"] > 0
    assert abs(data["energy_kJ"] / data["lower_bound_kJ"] - 1) <= 0.01
