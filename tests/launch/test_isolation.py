"""Two runs on one machine never mix, and the train takes commands only from its controller:
concurrent default runs, a rogue publisher on the run's own domain and namespace, and two runs
forced onto one domain and namespace."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from metro_ato.analysis.recorded_run import load_recorded_run
from metro_ato.analysis.report import tracking_result
from tests.conftest import REPO, release_domain_id, reserve_test_domain

pytestmark = pytest.mark.dds  # every test here starts DDS participants

KPIS = ("energy_kJ", "avg_speed_error_mps", "max_speed_error_mps", "stop_error_m",
        "avg_jerk_mps3", "arrival_time_error_s", "running_time_s")


def core_kpis(run, controller: str) -> dict:
    """The core closed loop on the recorded plan: what the run gives alone (lockstep is exact)."""
    from metro_ato.control.closed_loop import run_closed_loop
    from metro_ato.control.registry import make_controller
    from metro_ato.model.tables import TrainTables
    from metro_ato.plant.train_plant import PlantParams, TrainPlant
    from metro_ato.safety import compute_safety_limits

    v, line = run.vehicle, run.line
    plant = TrainPlant(v, line, PlantParams(delay_s=0.8, lag_s=0.2, dt_s=0.01))
    ctrl = make_controller(controller, 0.8, 0.2, 0.01, envelope=TrainTables(v, line))
    return run_closed_loop(run.profile, ctrl, plant,
                           limit=compute_safety_limits(v, line).safety).summary()


def start_run(out, *extra):
    """run_ato.py as a user starts it; the lockstep command timeout is raised so that a loaded
    machine cannot make the plant step without its controller (which would change the KPIs
    for a reason that is not the one tested here)."""
    return subprocess.Popen([sys.executable, "scripts/run_ato.py", "--out", str(out),
                             "--no-plots", "--command-timeout", "600", *extra], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(procs, timeout=300):
    """(stdout, stderr) of each run; a run still going after `timeout` fails the test with
    every run's output (all are killed), so a hang says where each run stood."""
    outputs = []
    try:
        for p in procs:
            outputs.append(p.communicate(timeout=timeout))
    except subprocess.TimeoutExpired as exc:
        for p in procs:
            if p.poll() is None:
                p.kill()
        tails = [f"--- run {i} (exit {p.wait()}):\n" + "\n".join(
            s[-3000:] for s in p.communicate()) for i, p in enumerate(procs)
            if i >= len(outputs)]
        raise AssertionError(f"{exc}\n" + "\n".join(tails)) from None
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    return outputs


def test_three_concurrent_default_runs_each_give_what_they_give_alone(tmp_path):
    controllers = ("atsmc-dob", "pid", "stsmc")
    procs = [start_run(tmp_path / c, "--controller", c) for c in controllers]
    outputs = finish(procs)
    assert [p.returncode for p in procs] == [0, 0, 0], outputs
    isolation = []
    for c, (_, err) in zip(controllers, outputs):
        summary = json.loads((tmp_path / c / "summary.json").read_text())
        run = load_recorded_run(str(tmp_path / c / "run.mcap"))
        assert summary["isolation"]["collisions"] == [] and "warning" not in err, err
        assert run.run_ids == {summary["isolation"]["run_id"]}
        core = core_kpis(run, c)
        for key in KPIS:
            assert summary["kpis"][key] == pytest.approx(core[key], rel=1e-12, abs=1e-12), (c, key)
        isolation.append(summary["isolation"])
    assert len({i["domain_id"] for i in isolation}) == 3   # a domain of its own each
    assert len({i["run_id"] for i in isolation}) == 3
    assert all(i["domain_reserved"] and i["discovery"] == "LOCALHOST" for i in isolation)


class _Rogue:
    """A node on the run's domain and namespace answering every train state with full
    traction (as the plant's controller would, same step) and publishing full-traction
    commands and fake states at 100 Hz besides, without the run's id or with another's."""

    def __init__(self, context, run_id: str) -> None:
        from rclpy.node import Node

        from metro_ato.nodes.messages import RowCodec
        from metro_ato.nodes.qos import publisher, subscription

        self.node = Node("rogue", context=context)
        self.codec = RowCodec("train/command", run_id=run_id)
        self.state_codec = RowCodec("train/state", run_id=run_id)
        self.any_state = RowCodec("train/state")
        self.commands = publisher(self.node, "train/command")
        self.states = publisher(self.node, "train/state")
        self.answered = self.spammed = 0
        self.last_step = -1000
        self._sub = subscription(self.node, "train/state", self._answer, raw=True)
        self._timer = self.node.create_timer(0.01, self._spam)

    def _answer(self, data: bytes) -> None:
        try:
            row = self.any_state.decode_cdr(data)
        except Exception:  # noqa: BLE001 - its own fake states come back too
            return
        self.last_step = int(row[0])
        self.commands.publish(self.codec.encode_cdr((row[0], row[1], 5.0, 0.0, 0.0, 0.0)))
        self.answered += 1

    def _spam(self) -> None:
        k = self.last_step
        self.commands.publish(self.codec.encode_cdr((k + 1, 0.0, 5.0, 0.0, 0.0, 0.0)))
        self.states.publish(self.state_codec.encode_cdr(
            (k + 1, 0.0, 0.0, 30.0, 0.0, 0.0, 0.0, 0.0, 0.0, 30.0, 0.0)))
        self.spammed += 1


@pytest.mark.parametrize("rogue_run_id", ["", "0000000000000bad"], ids=["no-run-id", "another"])
def test_a_rogue_publisher_on_the_same_domain_and_namespace_changes_nothing(
        ros_context, tmp_path, rogue_run_id):
    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.graph import GraphRun
    from metro_ato.nodes.identity import new_run_id

    context, _ = ros_context
    run_id = new_run_id()
    graph = GraphRun(Scenario(method="cruise", run_id=run_id), context,
                     str(tmp_path / "run.mcap"))
    rogue = _Rogue(context, rogue_run_id)
    graph.executor.add_node(rogue.node)
    try:
        assert graph.run_trip() == "arrived"
        plant, controller = graph.nodes["train_plant"], graph.nodes["tracking_controller"]
        foreign_plant, foreign_ctrl = dict(plant.guard.foreign), dict(controller.guard.foreign)
        events = [e for e in plant.events if e["event"] == "foreign-messages"]
        collisions = list(graph.launcher.collisions)
        not_recorded = dict(graph.nodes["recorder"].foreign)
    finally:
        graph.executor.remove_node(rogue.node)
        rogue.node.destroy_node()
        graph.close()
    # it answered each of the ~15,000 states of the trip, and spammed at 100 Hz of wall time
    assert rogue.answered > 15_000 and rogue.spammed > 300
    assert foreign_plant[("/train/command", rogue_run_id)] > 14_000
    assert foreign_ctrl[("/train/state", rogue_run_id)] > rogue.spammed / 2
    assert len(events) == 1 and "/train/command" in events[0]["message"]  # reported once
    assert any("/train/command" in c for c in collisions)
    assert not_recorded["/train/command"] > 14_000
    assert not_recorded["/train/state"] > rogue.spammed / 2
    run = load_recorded_run(str(tmp_path / "run.mcap"))
    assert run.run_ids == {run_id}
    recorded = tracking_result(run).summary()
    core = core_kpis(run, "atsmc-dob")
    for key in KPIS:
        assert recorded[key] == pytest.approx(core[key], rel=1e-12, abs=1e-12), key


def test_two_runs_forced_onto_one_domain_and_namespace_say_so_and_do_not_mix(tmp_path):
    domain = reserve_test_domain()
    release_domain_id(domain)  # free: the first run reserves it, the second finds it held
    procs = [start_run(tmp_path / name, "--domain-id", str(domain), "--namespace", "train1",
                       "--controller", name, "--method", "cruise") for name in ("atsmc", "pid")]
    outputs = finish(procs)
    assert [p.returncode for p in procs] == [0, 0], outputs
    for name, (_, err) in zip(("atsmc", "pid"), outputs):
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        collisions = summary["isolation"]["collisions"]
        assert collisions, (name, err)
        assert "warning:" in err   # on the console at once
        run = load_recorded_run(str(tmp_path / name / "run.mcap"))
        assert run.run_ids == {summary["isolation"]["run_id"]}
        core = core_kpis(run, name)
        for key in KPIS:
            assert summary["kpis"][key] == pytest.approx(core[key], rel=1e-12, abs=1e-12), \
                (name, key)
