"""Faults injected into the running node graph: a controller killed and restarted,
message loss and delay spikes, a slow or failing planner, a profile of another interval."""
from __future__ import annotations

import time

import numpy as np
import pytest

from metro_ato.analysis.recorded_run import load_recorded_run
from metro_ato.analysis.report import tracking_result
from metro_ato.safety.limits import compute_safety_limits

pytestmark = pytest.mark.dds  # every test here starts DDS participants


def _graph(ros_context, tmp_path, scenario, nodes=None):
    from metro_ato.nodes.graph import GraphRun

    context, _ = ros_context
    return GraphRun(scenario, context, str(tmp_path / "run.mcap"), nodes=nodes)


def _events(run, topic: str) -> list[str]:
    return [e["event"] for e in run.events if e["topic"] == topic]


def _under_ebi(run) -> float:
    """The smallest margin of the recorded true speed to the EBI limit [m/s]."""
    ebi = compute_safety_limits(run.vehicle, run.line).ebi
    s, v = run.column("state", "s_m"), run.column("state", "v_mps")
    return float(np.min(ebi.at(s) - v))


def _start_controller(params_file, domain: int, log_path):
    from metro_ato.launch.processes import start_node

    return start_node("tracking_controller", params_file, domain, log_path)


LATCHED_INPUTS = ("line/description", "line/vehicle", "line/safety_limit", "plan/profile")


def _controller_logs(tmp_path, second, launcher) -> str:
    """Both controller processes' output, the second one's state and how many readers the
    graph's participant sees on the latched topics the controller reads (the graph's own
    nodes' and the new controller's), for a failure message."""
    logs = [f"--- {name}:\n" + (tmp_path / name).read_text()[-4000:]
            for name in ("controller1.log", "controller2.log")]
    readers = ", ".join(f"{name} {launcher.count_subscribers(name)}" for name in LATCHED_INPUTS)
    return (f"second controller {'running' if second.poll() is None else 'exited'}; readers "
            f"seen: {readers}\n" + "\n".join(logs))


def _kill_and_restart_controller(ros_context, tmp_path, scenario):
    """Run `scenario` with the controller in its own process, SIGKILL it 40 s into the trip,
    start a new one a second after the watchdog brakes; returns (recorded run, plant node,
    plant step when the new controller was started)."""
    import signal

    from metro_ato.launch.processes import write_params_file

    params = write_params_file(scenario, None, tmp_path / "params.yaml")
    graph = _graph(ros_context, tmp_path, scenario,
                   nodes=("recorder", "line_data_server", "profile_planner", "train_plant"))
    first = second = None
    try:
        first = _start_controller(params, ros_context[1], tmp_path / "controller1.log")
        launcher = graph.launcher
        assert graph.spin_until(lambda: launcher.count_publishers("/train/command") == 1
                                and launcher.count_subscribers("/train/state") == 2, 30)
        assert not graph.wait_until_matched()
        plant = graph.nodes["train_plant"]
        launcher.depart()
        assert graph.spin_until(lambda: plant.trips.trip is not None
                                and plant.trips.trip.k >= 4000, 120)
        first.send_signal(signal.SIGKILL)
        first.wait(10)
        assert graph.spin_until(lambda: plant.trips.trip.watchdog_braking, 15), \
            "the watchdog must brake while the controller is dead"
        gone = time.monotonic()
        graph.spin_until(lambda: time.monotonic() - gone > 1.0, 5)  # the train brakes a while
        braked_at = plant.trips.trip.k
        second = _start_controller(params, ros_context[1], tmp_path / "controller2.log")
        finished = graph.spin_until(lambda: plant.trips.finished, 300)
        graph.drain()
        assert finished and plant.trips.outcome == "arrived", _controller_logs(tmp_path, second,
                                                                               launcher)
    finally:
        for proc in (first, second):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.wait(20)
        graph.close()
    return load_recorded_run(str(tmp_path / "run.mcap")), plant, braked_at


def test_controller_killed_and_restarted_mid_run(ros_context, tmp_path):
    """The controller process is SIGKILLed 40 s into the trip: the plant notices within its
    command timeout, holds the last command for 0.3 s of simulated time, then applies the safe
    brake; a new controller process gets the latched line data and profile, takes over, and
    the trip completes under the EBI limit."""
    from metro_ato.launch.scenario import Scenario

    run, plant, braked_at = _kill_and_restart_controller(ros_context, tmp_path,
                                                         Scenario(method="cruise"))
    # after the kill: silent, brake, resumed (a loaded machine may add a short silence before)
    after = [e for e in run.events if e["topic"] == "train/events" and e["step"] >= 4000]
    assert [e["event"] for e in after][:3] == [
        "controller-silent", "watchdog-brake", "commands-resumed"], after
    silent, brake = after[:2]
    # the brake comes watchdog_hold_s (30 steps) of simulated time after the last command
    assert 0 < brake["step"] - silent["step"] <= 30
    assert braked_at > brake["step"]
    result = tracking_result(run)
    assert abs(result.kpis.stop_error_m) < 0.5
    # the steps the plant drove without a command stay empty in the report (not shifted)
    assert result.meta["steps_without_command"] >= 30
    assert _under_ebi(run) > 0.0
    assert run.counts["/train/state"] == plant.trips.states_published  # nothing lost


def test_controller_killed_and_restarted_in_real_time_mode(ros_context, tmp_path):
    """The same kill in `--rate` mode (5x real time): the plant steps on its own clock, holds
    the last command for 0.3 s of simulated time, brakes, and the new controller takes over
    from the recovery reference; no lockstep timeout is involved."""
    from metro_ato.launch.scenario import Scenario

    # At 5x a second of wall time without a controller is 5 s of delay, and a new controller
    # process takes 4-12 s to start on a loaded machine: the trip may end a minute late.
    run, plant, braked_at = _kill_and_restart_controller(
        ros_context, tmp_path, Scenario(method="cruise", rate=5.0, max_overrun_s=300.0))
    after = [e for e in run.events if e["topic"] == "train/events" and e["step"] >= 4000]
    kinds = [e["event"] for e in after]
    assert "controller-silent" not in kinds  # the lockstep timeout only
    brakes = [e for e in after if e["event"] == "watchdog-brake"]
    assert brakes and brakes[0]["step"] < braked_at, after
    assert kinds[kinds.index("watchdog-brake", 0):][:2] == ["watchdog-brake",
                                                             "commands-resumed"], after
    control = [e["event"] for e in run.events if e["topic"] == "control/events"]
    assert "reference-recovered" in control, control
    result = tracking_result(run)
    assert abs(result.kpis.stop_error_m) < 0.5
    # the steps the plant drove without a command stay empty in the report (not shifted)
    assert result.meta["steps_without_command"] >= 30
    assert _under_ebi(run) > 0.0
    assert run.counts["/train/state"] == plant.trips.states_published  # nothing lost


def test_five_percent_message_loss_and_delay_spikes(ros_context, tmp_path):
    """5 % of states and commands lost, and 0.25 s delay spikes on both links: the trip
    completes under the EBI limit; the KPIs say how much worse it got (RELIABILITY.md)."""
    from metro_ato.launch.scenario import Scenario

    faults = dict(state_drop_rate=0.05, command_drop_rate=0.05, state_spike_rate=0.001,
                  command_spike_rate=0.001, state_spike_s=0.25, command_spike_s=0.25)
    graph = _graph(ros_context, tmp_path, Scenario(method="cruise", **faults))
    try:
        outcome = graph.run_trip()
        plant = graph.nodes["train_plant"]
        controller = graph.nodes["tracking_controller"]
        command_counts = plant._command_faults.counts()
        state_counts = controller._state_faults.counts()
    finally:
        graph.close()
    assert outcome == "arrived"
    for counts in (command_counts, state_counts):
        total = counts["delivered"] + counts["lost"]
        assert counts["spikes"] >= 3
        assert 0.05 < counts["lost"] / total < 0.10  # 5 % drops plus the spikes
    run = load_recorded_run(str(tmp_path / "run.mcap"))
    result = tracking_result(run)
    assert abs(result.kpis.stop_error_m) < 1.0
    assert abs(result.kpis.arrival_time_error_s) < 30.0
    assert _under_ebi(run) > 0.0
    # a 0.25 s spike outlasts neither the 0.3 s watchdog hold nor the 0.3 s state timeout
    assert "watchdog-brake" not in _events(run, "train/events")
    assert run.train_status[-1]["command_faults"] == command_counts


def test_a_spike_longer_than_the_watchdog_hold_brakes_and_recovers(ros_context, tmp_path):
    """Command delay spikes of 0.5 s (> the 0.3 s hold): the plant brakes during each one,
    says so, and gives control back when commands return; the trip still completes."""
    from metro_ato.launch.scenario import Scenario

    graph = _graph(ros_context, tmp_path, Scenario(method="cruise", command_spike_rate=0.0005,
                                                   command_spike_s=0.5, state_spike_rate=0.0005,
                                                   state_spike_s=0.5))
    try:
        outcome = graph.run_trip()
    finally:
        graph.close()
    assert outcome == "arrived"
    run = load_recorded_run(str(tmp_path / "run.mcap"))
    train, control = _events(run, "train/events"), _events(run, "control/events")
    assert "watchdog-brake" in train and "commands-resumed" in train
    assert "stale-state" in control and "state-fresh" in control
    stale = run.commands[run.commands[:, 5] == 4]
    assert len(stale) > 0 and np.all(stale[:, 2] < 0)  # the safe command brakes
    assert _under_ebi(run) > 0.0


def test_failing_planner_keeps_the_train_at_the_platform(ros_context, tmp_path):
    """An infeasible trip time: the planner says why, the train never departs."""
    from metro_ato.launch.scenario import Scenario

    graph = _graph(ros_context, tmp_path, Scenario(trip_time_s=120.0))
    try:
        outcome = graph.run_trip()
        plant = graph.nodes["train_plant"]
        assert not plant.trips.departed
    finally:
        graph.close()
    assert outcome == "plan-failed"
    run = load_recorded_run(str(tmp_path / "run.mcap"))
    assert run.plan_status["state"] == "failed"
    assert "minimum running time" in run.plan_status["message"]
    assert run.train_status[-1]["state"] == "waiting"
    assert "/train/state" not in run.counts


def test_planner_crash_is_reported_not_hung(ros_context, tmp_path, monkeypatch):
    """A bug inside the planner (not a MetroAtoError) ends the run at once with its message."""
    import metro_ato.nodes.planner_node as planner_node
    from metro_ato.launch.scenario import Scenario

    def broken(*args, **kwargs):
        raise ZeroDivisionError("injected planner bug")
    monkeypatch.setattr(planner_node, "plan_trip", broken)
    graph = _graph(ros_context, tmp_path, Scenario(method="cruise"))
    started = time.monotonic()
    try:
        outcome = graph.run_trip(plan_timeout_s=60.0)
        assert not graph.nodes["train_plant"].trips.departed
    finally:
        graph.close()
    assert outcome == "plan-failed"
    assert time.monotonic() - started < 30.0
    status = load_recorded_run(str(tmp_path / "run.mcap")).plan_status
    assert "internal error" in status["message"] and "injected planner bug" in status["message"]


def test_slow_planner_train_waits_then_runs(ros_context, tmp_path, monkeypatch):
    """Planning takes 3 s of wall time: the train waits at the platform (no state, status
    'waiting') while the planner reports 'planning', then departs and arrives."""
    import metro_ato.nodes.planner_node as planner_node
    from metro_ato.launch.scenario import Scenario

    real_plan = planner_node.plan_trip

    def slow(*args, **kwargs):
        time.sleep(3.0)
        return real_plan(*args, **kwargs)
    monkeypatch.setattr(planner_node, "plan_trip", slow)
    graph = _graph(ros_context, tmp_path, Scenario(method="cruise"))
    try:
        assert not graph.wait_until_matched()
        graph.launcher.depart()
        launcher = graph.launcher
        # until both statuses have come (an event, not a fixed wait: a loaded machine may take
        # longer than any fixed one), well inside the 3 s of planning
        assert graph.spin_until(lambda: launcher.plan_status.get("state") == "planning"
                                and "state" in launcher.train_status, 10)
        plant = graph.nodes["train_plant"]
        assert not plant.trips.departed
        assert launcher.plan_status["state"] == "planning"
        assert launcher.train_status["state"] == "waiting"
        assert graph.spin_until(lambda: plant.trips.finished, 120)
        assert plant.trips.outcome == "arrived"
    finally:
        graph.close()


def test_no_departure_on_a_profile_of_another_interval(ros_context, tmp_path):
    """A reference that does not end at this interval's stop: the plant refuses to depart,
    the controller rejects it, both say why; the right profile then runs normally."""
    from metro_ato.io import load_interval, load_train
    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.messages import table_msg
    from metro_ato.nodes.qos import publisher
    from metro_ato.planning.api import plan
    from metro_ato.planning.problem import PlanningProblem
    from metro_ato.profile import PROFILE_FIELDS

    graph = _graph(ros_context, tmp_path, Scenario(),
                   nodes=("recorder", "line_data_server", "tracking_controller", "train_plant"))
    profile_pub = publisher(graph.launcher, "plan/profile")
    good = plan(PlanningProblem(load_train(), load_interval(), 150.0), method="cruise").profile
    rows = np.column_stack([getattr(good, f) for f in PROFILE_FIELDS])
    short = rows[rows[:, 1] <= 1500.0].copy()
    short[-1, 2:4] = 0.0  # a well-formed profile that stops at 1500 m
    try:
        assert graph.spin_until(lambda: graph.launcher.count_subscribers("/plan/profile") >= 3,
                                20)
        plant, controller = graph.nodes["train_plant"], graph.nodes["tracking_controller"]
        profile_pub.publish(table_msg("plan/profile", short))
        graph.launcher.depart()
        # the refusal is an event (a loaded machine may be slower than any fixed wait); then
        # the train must still stand a second later
        assert graph.spin_until(
            lambda: "departure refused" in graph.launcher.train_status.get("message", ""), 20)
        t0 = time.monotonic()
        graph.spin_until(lambda: time.monotonic() - t0 > 1.0, 5)
        assert not plant.trips.departed
        assert "departure refused" in graph.launcher.train_status["message"]
        assert "to 2045.0 m" in graph.launcher.train_status["message"]
        assert [e["event"] for e in controller.events] == ["profile-rejected"]
        profile_pub.publish(table_msg("plan/profile", rows))
        assert graph.spin_until(lambda: plant.trips.finished, 120)
        assert plant.trips.outcome == "arrived"
    finally:
        graph.close()


@pytest.mark.parametrize("name, value", [("drop_rate", 1.0), ("spike_s", -1.0)])
def test_fault_parameters_out_of_range_are_rejected(name, value):
    from metro_ato.errors import ParameterError
    from metro_ato.nodes.faults import LinkFaults

    with pytest.raises(ParameterError, match=name):
        LinkFaults(**{name: value})
