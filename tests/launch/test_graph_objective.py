"""`run_ato.py --objective net`: the planner node plans for the net electrical energy and says
so in plan/status and summary.json."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import REPO

pytestmark = pytest.mark.dds  # the run starts DDS participants

# A short RR-ABC search: with this budget the net and the traction objective lead the search to
# different profiles on the default interval at 153 s, so the plan shows which objective it
# minimised. (The default 147 s is 0.05 s above the minimum running time with the graph's
# headroom: the one plan on time is the fastest, whatever the objective.)
BUDGET = 1000
TRIP_TIME_S = 153.0


def _core_plan(objective: str):
    """The planner node's problem (default scenario) planned by the core with `objective`."""
    from metro_ato.io import load_interval, load_train
    from metro_ato.launch.scenario import Scenario
    from metro_ato.planning.headroom import plan_for_tracking
    from metro_ato.planning.problem import PlanningProblem

    s = Scenario()
    problem = PlanningProblem(
        load_train(), load_interval(), TRIP_TIME_S, speed_limit=s.speed_limit,
        traction_share=s.traction_share, braking_share=s.braking_share,
        speed_margin_mps=s.speed_margin_mps, objective=objective)
    return plan_for_tracking(problem, "rr-abc", s.seed, BUDGET).result


def test_run_ato_plans_with_the_net_objective(tmp_path):
    out = subprocess.run([sys.executable, "scripts/run_ato.py", "--out", str(tmp_path),
                          "--no-plots", "--method", "rr-abc", "--budget", str(BUDGET),
                          "--trip-time", str(TRIP_TIME_S), "--objective", "net"], cwd=REPO,
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["outcome"] == "arrived"
    assert summary["scenario"]["objective"] == "net"
    status = summary["plan"]
    assert status["state"] == "ready" and status["objective"] == "net"
    net, traction = _core_plan("net"), _core_plan("traction")
    # the node's plan is the core's net-objective plan, not the traction one
    assert status["energy_kJ"] == pytest.approx(net.energy_j / 1e3, rel=1e-12)
    assert status["net_electrical_kJ"] == pytest.approx(
        net.electrical.kpis()["net_electrical_kJ"], rel=1e-12)
    assert abs(net.energy_j - traction.energy_j) / traction.energy_j > 1e-3
