"""A whole trip through the node graph in one process: KPIs, recording, contract."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.analysis.recorded_run import load_recorded_run
from metro_ato.analysis.report import tracking_result
from metro_ato.io import load_train
from metro_ato.nodes.contract import load_contract
from tests.conftest import release_domain_id, reserve_test_domain

pytestmark = pytest.mark.dds  # every test here starts DDS participants


@pytest.fixture(scope="module")
def default_trip(tmp_path_factory):
    """The default scenario (RR-ABC, ATSMC+DOB, T_d 0.8 s, tau 0.2 s) through the graph."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.graph import GraphRun

    domain = reserve_test_domain()
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    mcap = tmp_path_factory.mktemp("trip") / "run.mcap"
    graph = GraphRun(Scenario(), context, str(mcap))
    try:
        outcome = graph.run_trip()
        plant, controller = graph.nodes["train_plant"], graph.nodes["tracking_controller"]
        info = {"outcome": outcome, "received": dict(graph.nodes["recorder"].received),
                "states_published": plant.trips.states_published,
                "commands_published": controller.answered,
                "plan_status": dict(graph.launcher.plan_status)}
        # the running graph against the contract, while it still runs
        contract = {}
        for spec in load_contract().values():
            name = graph.launcher.resolve_topic_name(spec.name)
            pubs = graph.launcher.get_publishers_info_by_topic(name)
            subs = graph.launcher.get_subscriptions_info_by_topic(name)
            contract[spec.name] = ({p.node_name for p in pubs}, {s.node_name for s in subs},
                                   {p.topic_type for p in pubs + subs})
        info["graph"] = contract
    finally:
        graph.close()
        rclpy.shutdown(context=context)
        release_domain_id(domain)
    return mcap, info


@pytest.fixture(scope="module")
def default_recording(default_trip):
    """The default trip's recording, read once for the tests that only read it."""
    mcap, _ = default_trip
    return load_recorded_run(str(mcap))


def test_trip_arrives(default_trip):
    _, info = default_trip
    assert info["outcome"] == "arrived"
    assert info["plan_status"]["state"] == "ready"
    assert info["plan_status"]["method"] == "rr-abc"


def test_graph_kpis_equal_the_core_closed_loop(default_recording):
    """Lockstep is exact: the recorded trip's KPIs are the core closed loop's, digit for digit."""
    from metro_ato.control.closed_loop import run_closed_loop
    from metro_ato.control.registry import make_controller
    from metro_ato.model.tables import TrainTables
    from metro_ato.plant.train_plant import PlantParams, TrainPlant
    from metro_ato.safety import compute_safety_limits

    run = default_recording
    graph = tracking_result(run).summary()
    v, line, profile = run.vehicle, run.line, run.profile
    plant = TrainPlant(v, line, PlantParams(delay_s=0.8, lag_s=0.2, dt_s=0.01))
    controller = make_controller("atsmc-dob", 0.8, 0.2, 0.01, envelope=TrainTables(v, line))
    core = run_closed_loop(profile, controller, plant,
                           limit=compute_safety_limits(v, line).safety).summary()
    for key in ("energy_kJ", "avg_speed_error_mps", "max_speed_error_mps", "stop_error_m",
                "avg_jerk_mps3", "arrival_time_error_s", "running_time_s",
                "min_safety_margin_mps", "electrical_drawn_kJ", "regenerated_kJ",
                "auxiliary_kJ", "net_electrical_kJ"):
        assert graph[key] == pytest.approx(core[key], rel=1e-12, abs=1e-12), key
    # the recorded train carries the train file's electrical side (data/qingdao_l6_train.yaml)
    assert v.electrical == load_train().electrical and graph["auxiliary_kJ"] > 0.0


def test_recording_holds_every_message(default_trip, default_recording):
    _, info = default_trip
    run = default_recording
    received = info["received"]
    assert run.counts == {t: n for t, n in received.items() if n}  # file == what arrived
    assert received["/train/state"] == info["states_published"]
    assert received["/clock"] == info["states_published"]
    assert received["/train/command"] == info["commands_published"]
    for latched in ("/line/description", "/line/vehicle", "/line/safety_limit", "/plan/profile",
                    "/train/depart"):
        assert received[latched] == 1
    steps = run.states[:, 0]
    assert np.array_equal(steps, np.arange(steps[0], steps[0] + len(steps)))  # no gap
    assert not run.truncated and not run.warnings


def test_recording_reads_back_with_mcap_ros2_and_rosbags(default_trip):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    mcap, info = default_trip
    with open(mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        states = [m.data for _, ch, _, m in reader.iter_decoded_messages(
            topics=["/train/state"])]
        header = reader.get_header()
    assert header.profile == "ros2"
    assert len(states) == info["states_published"]
    with AnyReader([mcap], default_typestore=get_typestore(Stores.ROS2_KILTED)) as bag:
        conns = [c for c in bag.connections if c.topic == "/train/state"]
        rows = [bag.deserialize(raw, c.msgtype).data for c, _, raw in bag.messages(conns)]
        counts = {c.topic: c.msgcount for c in bag.connections}
    assert len(rows) == len(states)
    np.testing.assert_array_equal(np.asarray(rows[100]), np.asarray(states[100]))
    assert counts["/clock"] == info["states_published"]


def test_running_graph_matches_the_contract(default_trip):
    _, info = default_trip
    type_names = {"std_msgs/msg/Float64MultiArray", "std_msgs/msg/String",
                  "std_msgs/msg/Float64", "rosgraph_msgs/msg/Clock"}
    for spec in load_contract().values():
        pubs, subs, types = info["graph"][spec.name]
        assert types == {spec.type_name} and spec.type_name in type_names
        if spec.publisher == "external":
            assert pubs == set()
        else:
            assert pubs == {spec.publisher}, spec.name
        assert set(spec.subscribers) <= subs, spec.name


def _trip(tmp, scenario, domain_offset=0):
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from metro_ato.nodes.graph import GraphRun

    domain = reserve_test_domain()
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    graph = GraphRun(scenario, context, str(tmp / "run.mcap"))
    try:
        outcome = graph.run_trip()
        plant = graph.nodes["train_plant"]
        wall = plant.times.trip_wall_s
    finally:
        graph.close()
        rclpy.shutdown(context=context)
        release_domain_id(domain)
    return outcome, wall, load_recorded_run(str(tmp / "run.mcap"))


def test_lockstep_is_deterministic(default_recording, tmp_path):
    """The same inputs give the same recording: every state and command, bit for bit."""
    from metro_ato.launch.scenario import Scenario

    first = default_recording
    outcome, _, second = _trip(tmp_path, Scenario())
    assert outcome == "arrived"
    assert second.counts == first.counts
    np.testing.assert_array_equal(second.states, first.states)
    np.testing.assert_array_equal(second.commands, first.commands)
    assert second.profile.as_dict() == first.profile.as_dict()


def test_real_time_rate_paces_the_plant(tmp_path):
    """--rate 10: the 147 s trip takes about 15 s of wall time (the test runs alone; the graph
    does several times that in lockstep). The watchdog is not under test here: its hold is
    10 s of simulated time (1 s of wall time), since at 10x a 100 ms scheduling stall of a
    loaded machine is already 1 s of simulated time."""
    from metro_ato.launch.scenario import Scenario

    outcome, wall, run = _trip(tmp_path, Scenario(method="cruise", rate=10.0,
                                                  watchdog_hold_s=10.0))
    assert outcome == "arrived"
    simulated = (run.states[-1, 0] - run.states[0, 0]) * 0.01
    assert simulated / 10.0 * 0.95 < wall < simulated / 10.0 * 1.25
