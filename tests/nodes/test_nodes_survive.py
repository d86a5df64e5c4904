"""Over DDS: the tracking controller and the train plant keep running after malformed messages
on every topic they subscribe to. Each bad message is counted as rejected (and logged), and the
node still answers the next good message correctly."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from metro_ato.nodes.messages import json_msg, table_msg

pytestmark = pytest.mark.dds  # every test here starts DDS participants

GARBLED_LINE = "format: metro_ato.line/1\nlength: [2045\n"
NAN_LINE = "format: metro_ato.line/1\nlength: .nan\n"


def relabelled(msg, label):
    columns = msg.layout.dim[1]
    msg.layout.dim = [msg.layout.dim[0], MultiArrayDimension(label=label, size=columns.size,
                                                             stride=columns.stride)]
    return msg


def bad_tables(topic_name, good_row):
    """Malformed versions of a one-row table on `topic_name` (the fields of `good_row`)."""
    k = len(good_row)
    out = []
    for i, value in ((0, math.nan), (1, math.inf), (2, -math.inf), (k - 1, math.nan)):
        row = list(good_row)
        row[i] = value
        out.append(table_msg(topic_name, [row]))
    out.append(table_msg(topic_name, [good_row, good_row]))               # two rows
    out.append(relabelled(table_msg(topic_name, [good_row]), "a,b"))      # wrong labels
    short = table_msg(topic_name, [good_row])
    short.data = short.data[:-2]                                          # truncated data
    out.append(short)
    out.append(Float64MultiArray(data=list(good_row)))                    # no layout
    return out


@pytest.fixture(scope="module")
def profile_rows():
    """A trapezoidal reference over the 2045 m Qingdao interval in 160 s (0.8 m/s^2 up and
    down, cruising at 14.4 m/s) as plan/profile rows: cheap, and all the nodes need."""
    a, total = 0.8, 160.0
    cruise = (total - math.sqrt(total ** 2 - 4 * 2045.0 / a)) * a / 2
    t = np.linspace(0.0, total, 1601)
    v = np.minimum.reduce([a * t, np.full_like(t, cruise), a * (total - t)]).clip(0.0)
    s = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (v[1:] + v[:-1]))])
    acc = np.where(v < cruise - 1e-9, np.where(t < total / 2, a, -a), 0.0)
    mode = np.where(acc > 0, 0, np.where(acc < 0, 3, 1))
    return np.column_stack([t, s, v, acc, mode])


@pytest.fixture
def graph(ros_context, profile_rows):
    """The line data server, the node under test (added by the test) and an injector node."""
    from rclpy.node import Node

    from metro_ato.nodes.line_server import LineDataServer
    from metro_ato.nodes.qos import publisher, subscription
    from metro_ato.nodes.runtime import make_executor
    context, _ = ros_context
    executor = make_executor("single", context)
    nodes = [LineDataServer(context=context), Node("injector", context=context)]
    injector = nodes[1]
    pubs = {name: publisher(injector, name) for name in (
        "plan/profile", "train/state", "train/command", "train/depart", "line/description")}
    heard = {"train/command": [], "train/state": []}
    injector.subs = [subscription(injector, name, lambda m, n=name: heard[n].append(list(m.data)))
                     for name in heard]
    for node in nodes:
        executor.add_node(node)

    class Graph:
        def add(self, node):
            nodes.append(node)
            executor.add_node(node)
            return node

        def publish(self, name, msg):
            pubs[name].publish(msg)

        def spin_until(self, done, timeout_s=15.0):
            deadline = time.monotonic() + timeout_s
            while not done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.02)
            return done()

        def feed(self, name, messages, rejected):
            """Publish each message and spin until `rejected()` counts it (a latched topic
            keeps only the last message, so they go one at a time)."""
            for msg in messages:
                before = rejected()
                self.publish(name, msg)
                assert self.spin_until(lambda: rejected() == before + 1), (name, msg)

        def spin_for(self, seconds):
            self.spin_until(lambda: False, seconds)
    g = Graph()
    g.context, g.heard, g.profile_rows = context, heard, profile_rows
    try:
        yield g
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()


def bad_profiles(rows):
    nan = rows.copy()
    nan[5, 2] = math.nan
    backwards = rows.copy()
    backwards[:, 0] = backwards[::-1, 0]
    mode = rows.copy()
    mode[3, 4] = 42.0
    long = rows.copy()
    long[-1, 0] = 1e9
    return [table_msg("plan/profile", r) for r in (nan, backwards, mode, long)] + [
        relabelled(table_msg("plan/profile", rows), "t,s,v,a,m")]


def test_the_controller_keeps_answering_after_malformed_messages(graph):
    from metro_ato.nodes.controller_node import TrackingControllerNode
    controller = graph.add(TrackingControllerNode(context=graph.context))
    graph.publish("plan/profile", table_msg("plan/profile", graph.profile_rows))
    assert graph.spin_until(lambda: controller.trip_tracking.supervisor is not None)
    good = [80.0, 0.8, 5.0, 6.0, 0.5, 1e5, 0.0, 0.5, 5.0, 6.0, 0.0]
    states = bad_tables("train/state", good)
    for msg in states:
        graph.publish("train/state", msg)
    graph.feed("line/description", [String(data=GARBLED_LINE), String(data=NAN_LINE)],
               lambda: controller.scenario_inbox.rejected)
    profiles = bad_profiles(graph.profile_rows)
    graph.feed("plan/profile", profiles, lambda: controller.profile_inbox.rejected)
    graph.publish("train/state", table_msg("train/state", [good]))
    assert graph.spin_until(lambda: len(graph.heard["train/command"]) == 1)
    graph.spin_for(0.3)
    # (the state with NaN in the last field, `emergency`, is rejected like the others)
    assert controller.guard.rejected == len(states)
    assert controller.scenario_inbox.rejected == 2 and controller.profile_inbox.rejected == len(profiles)
    step, t, a_cmd, s_ref, v_ref, status = graph.heard["train/command"][0]
    assert (step, t) == (80.0, 0.8) and math.isfinite(a_cmd) and status in (0.0, 1.0)
    assert controller.answered == 1 and len(graph.heard["train/command"]) == 1


def test_the_plant_keeps_stepping_after_malformed_messages(graph):
    from rclpy.parameter import Parameter

    from metro_ato.nodes.plant_node import TrainPlantNode
    # no lockstep command timeout: the plant must not step on by itself while the test feeds it
    plant = graph.add(TrainPlantNode(context=graph.context, parameter_overrides=[
        Parameter("command_timeout_s", value=600.0)]))
    graph.publish("plan/profile", table_msg("plan/profile", graph.profile_rows))
    trips = plant.trips
    assert graph.spin_until(lambda: trips.plant is not None and trips.profile is not None)
    good_profile = plant.trips.profile
    profiles = bad_profiles(graph.profile_rows)
    graph.feed("plan/profile", profiles, lambda: plant.profile_inbox.rejected)
    graph.feed("line/description", [String(data=GARBLED_LINE)], lambda: plant.scenario_inbox.rejected)
    graph.publish("train/depart", json_msg({"trip": 1}))
    assert graph.spin_until(lambda: len(graph.heard["train/state"]) == 1)
    first = graph.heard["train/state"][0]
    k = int(first[0])
    trip = plant.trips.trip
    assert k == trip.k == -trip.lead_steps < 0  # the steps before the departure
    assert plant.trips.profile is good_profile and plant.profile_inbox.rejected == len(profiles)
    good = [float(k), k * 0.01, 0.3, 0.0, 0.0, 0.0]
    commands = bad_tables("train/command", good)
    for msg in commands:
        graph.publish("train/command", msg)
    graph.publish("train/command", table_msg("train/command", [good]))
    assert graph.spin_until(lambda: len(graph.heard["train/state"]) == 2)
    graph.spin_for(0.3)
    assert plant.guard.rejected == len(commands) and plant.scenario_inbox.rejected == 1
    assert graph.heard["train/state"][1][0] == k + 1 and plant.trips.trip.last_command == 0.3
    assert len(graph.heard["train/state"]) == 2 and not plant.trips.finished
    # a finite but absurd command is not a malformed message: the plant brakes on it (below)
    graph.publish("train/command", table_msg("train/command", [[k + 1.0, 0.0, 1e300, 0, 0, 1]]))
    assert graph.spin_until(lambda: len(graph.heard["train/state"]) == 3)
    assert plant.trips.trip.last_command == 1e300
    assert all(map(math.isfinite, graph.heard["train/state"][2]))


def test_the_plant_brakes_on_absurd_commands_and_saturates_large_ones():
    from metro_ato.io import load_interval, load_train
    from metro_ato.plant.train_plant import PlantParams, TrainPlant
    vehicle = load_train()
    top = vehicle.traction.force_n(0.0) / vehicle.effective_mass_kg  # 0.553 m/s^2 at rest
    outcomes = {}
    for command in (1e300, 1e10, 5.0):
        plant = TrainPlant(vehicle, load_interval(), PlantParams(delay_s=0.1, lag_s=0.1))
        plant.reset()
        states = [plant.step(command) for _ in range(300)]
        outcomes[command] = (max(st.a_mps2 for st in states), states[-1].v_mps)
    assert outcomes[1e300] == (0.0, 0.0) and outcomes[1e10] == (0.0, 0.0)  # fail safe: brake
    assert 0.5 < outcomes[5.0][0] <= top and outcomes[5.0][1] > 1.0     # saturated at the envelope


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, -150.0, 0.0])
def test_the_planner_ignores_a_bad_trip_time_request(ros_context, value):
    from std_msgs.msg import Float64

    from metro_ato.nodes.planner_node import ProfilePlanner
    context, _ = ros_context
    planner = ProfilePlanner(context=context)
    try:
        planner._on_request(Float64(data=value))  # the subscription's callback
        assert planner.settings["trip_time_s"] == 147.0 and not planner.worker.busy()
    finally:
        planner.destroy_node()


def test_a_trip_time_requested_while_planning_is_planned_next(graph, monkeypatch):
    """plan/request during a plan: the worker plans the new trip time once it is done (the
    request is not lost because a worker was busy)."""
    import threading

    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64

    import metro_ato.nodes.planner_node as planner_node
    release, planned = threading.Event(), []
    real_plan = planner_node.plan_trip

    def held(problem, settings, progress):
        planned.append(problem.trip_time_s)
        if len(planned) == 1:
            release.wait(30.0)
        return real_plan(problem, settings, progress)
    monkeypatch.setattr(planner_node, "plan_trip", held)
    planner = graph.add(planner_node.ProfilePlanner(context=graph.context, parameter_overrides=[
        Parameter("method", value="cruise")]))
    assert graph.spin_until(lambda: planned == [147.0])
    planner._on_request(Float64(data=150.0))  # the subscription's callback, while busy
    release.set()
    assert graph.spin_until(lambda: planner.plans_done == 2 and not planner.worker.busy(), 60.0)
    assert planned == [147.0, 150.0]
    assert planner.result.running_time_s == pytest.approx(150.0, abs=0.5)


def test_the_controller_survives_a_huge_measured_speed(graph):
    """A finite but absurd measurement (v = 1e300 m/s) gets a finite command, and the next
    state is answered too (an OverflowError in the SMC arithmetic once ended the node)."""
    from metro_ato.nodes.controller_node import TrackingControllerNode
    controller = graph.add(TrackingControllerNode(context=graph.context))
    graph.publish("plan/profile", table_msg("plan/profile", graph.profile_rows))
    assert graph.spin_until(lambda: controller.trip_tracking.supervisor is not None)
    huge = [80.0, 0.8, 5.0, 6.0, 0.5, 1e5, 0.0, 0.5, 5.0, 1e300, 0.0]
    graph.publish("train/state", table_msg("train/state", [huge]))
    graph.publish("train/state", table_msg("train/state", [[81.0, 0.81, *huge[2:9], 6.0, 0.0]]))
    assert graph.spin_until(lambda: len(graph.heard["train/command"]) == 2)
    assert all(math.isfinite(command[2]) for command in graph.heard["train/command"])


def test_the_launcher_ignores_garbled_status(ros_context):
    from metro_ato.nodes.launcher import Launcher
    context, _ = ros_context
    launcher = Launcher(context=context)
    try:
        for text in ("{not json", "[1, 2]", "", "[" * 100_000, '{"state": ' + "9" * 5000 + "}"):
            launcher._on_plan(String(data=text))      # the plan/status callback
            launcher._on_train(String(data=text))     # the train/status callback
        assert launcher.plan_status == {} and launcher.train_status == {}
        assert not launcher.finished.done()
        launcher._on_train(String(data='{"state": "arrived", "t_s": 150.0}'))
        assert launcher.finished.result() == "arrived"
    finally:
        launcher.destroy_node()


def test_in_real_time_mode_the_plant_ignores_commands_older_than_the_watchdog_hold(graph):
    """A controller working through a backlog (after a restart or a stall) answers states
    long gone: such a command is not fresh and never applied; a current one is."""
    from rclpy.parameter import Parameter

    from metro_ato.nodes.plant_node import TrainPlantNode
    plant = graph.add(TrainPlantNode(context=graph.context, parameter_overrides=[
        Parameter("rate", value=0.5)]))  # 20 ms of wall time per 10 ms step
    graph.publish("plan/profile", table_msg("plan/profile", graph.profile_rows))
    trips = plant.trips
    assert graph.spin_until(lambda: trips.plant is not None and trips.profile is not None)
    graph.publish("train/depart", json_msg({"trip": 1}))
    assert graph.spin_until(lambda: len(graph.heard["train/state"]) >= 1)
    first = int(graph.heard["train/state"][0][0])
    trip = plant.trips.trip
    assert graph.spin_until(lambda: trip.k >= first + trip.hold_steps + 10)
    old = trip.k - trip.hold_steps - 5
    assert old > trip.fresh_step  # newer than anything applied: only its age makes it stale
    graph.publish("train/command", table_msg("train/command",
                                             [[float(old), old * 0.01, 0.4, 0, 0, 0]]))
    assert graph.spin_until(lambda: plant.stale_commands == 1)
    assert plant.trips.trip.fresh_step < old and plant.trips.trip.watchdog_braking
    now = plant.trips.trip.k
    graph.publish("train/command", table_msg("train/command",
                                             [[float(now), now * 0.01, 0.4, 0, 0, 0]]))
    assert graph.spin_until(lambda: plant.trips.trip.fresh_step == now)
    assert plant.stale_commands == 1 and not plant.trips.trip.watchdog_braking


def _gated_plant(graph, readers: str, timeout_s: float):
    from rclpy.parameter import Parameter

    from metro_ato.nodes.plant_node import TrainPlantNode
    plant = graph.add(TrainPlantNode(context=graph.context, parameter_overrides=[
        Parameter("command_timeout_s", value=600.0), Parameter("departure_readers", value=readers),
        Parameter("match_timeout_s", value=timeout_s)]))
    graph.publish("plan/profile", table_msg("plan/profile", graph.profile_rows))
    trips = plant.trips
    assert graph.spin_until(lambda: trips.plant is not None and trips.profile is not None)
    return plant


def test_the_departure_waits_for_the_named_readers_then_goes_with_a_warning(graph):
    """No recorder and no controller in the graph: the plant waits match_timeout_s for them,
    then departs and says on train/events which readers miss the start."""
    plant = _gated_plant(graph, "tracking_controller,recorder", 1.5)
    graph.publish("train/depart", json_msg({"trip": 1}))
    graph.spin_for(0.5)
    assert not plant.trips.departed
    unreported = "the recorder has not reported the writer matched (recorder/status)"
    assert sorted(plant.missing_readers()) == sorted([
        "/clock: recorder", f"/clock: {unreported}", f"/control/events: {unreported}",
        "/train/command: the controller has not reported its writer and reader matched "
        "(control/status)", "/train/command: tracking_controller",
        "/plan/profile: the controller has not reported tracking the plant's "
        "plan (control/status)",
        f"/train/command: {unreported}", f"/train/events: {unreported}",
        "/train/state: recorder", f"/train/state: {unreported}",
        "/train/state: tracking_controller"])
    assert graph.spin_until(lambda: plant.trips.departed, 10.0)
    kinds = [e["event"] for e in plant.events]
    assert kinds == ["readers-missing"]
    assert "/train/state: recorder" in plant.events[0]["message"]
    assert plant.events[0]["step"] == plant.trips.trip.k == -plant.trips.trip.lead_steps


def test_the_departure_waits_for_the_recorder_to_hear_the_writers(graph):
    """A reader matched on the writer's side is not enough: the plant goes only once the
    recorder reports on recorder/status that its readers matched the plant's writers."""
    from rclpy.node import Node

    from metro_ato.nodes.qos import publisher, subscription
    plant = _gated_plant(graph, "recorder", 60.0)
    graph.publish("train/depart", json_msg({"trip": 1}))
    graph.spin_for(0.3)
    assert not plant.trips.departed and plant.missing_readers()[:2] == ["/train/state: recorder",
                                                                   "/clock: recorder"]
    reader = graph.add(Node("recorder", context=graph.context))
    reader.subs = [subscription(reader, name, lambda m: None, raw=True)
                   for name in ("train/state", "/clock")]
    status = publisher(reader, "recorder/status")
    assert graph.spin_until(lambda: len(plant.missing_readers()) == 3)
    graph.spin_for(0.3)
    assert not plant.trips.departed
    status.publish(json_msg({"state": "recording", "writers_matched": ["/clock", "train/state"]}))
    assert graph.spin_until(lambda: len(plant.missing_readers()) == 1)
    assert not plant.trips.departed and plant.missing_readers() == [
        "/train/events: the recorder has not reported the writer matched (recorder/status)"]
    status.publish(json_msg({"state": "recording",
                             "writers_matched": ["/clock", "train/events", "train/state"]}))
    assert graph.spin_until(lambda: plant.trips.departed, 10.0)
    assert plant.events == [] and plant.missing_readers() == []


def test_the_departure_waits_for_the_controller_to_track_the_plants_profile(graph):
    """A controller matched on both sides but tracking another profile (or none yet) would not
    answer the first states: the plant goes once control/status names the plant's profile."""
    from rclpy.node import Node

    from metro_ato.nodes.qos import publisher, subscription
    plant = _gated_plant(graph, "tracking_controller", 60.0)
    controller = graph.add(Node("tracking_controller", context=graph.context))
    controller.endpoints = [publisher(controller, "train/command"),
                            subscription(controller, "train/state", lambda m: None, raw=True)]
    status = publisher(controller, "control/status")
    graph.publish("train/depart", json_msg({"trip": 1}))
    unreported = ("/train/command: the controller has not reported its writer and reader "
                  "matched (control/status)")
    assert graph.spin_until(lambda: plant.missing_readers() == [unreported, (
        "/plan/profile: the controller has not reported tracking the plant's "
        "plan (control/status)")])
    status.publish(json_msg({"state": "waiting", "command_readers_matched": True,
                             "tracking": None}))
    assert graph.spin_until(lambda: unreported not in plant.missing_readers())
    graph.spin_for(0.3)
    assert not plant.trips.departed
    status.publish(json_msg({"state": "ready", "command_readers_matched": True,
                             "tracking": plant.trips.profile.digest()}))
    assert graph.spin_until(lambda: plant.trips.departed, 10.0)
    assert plant.events == [] and plant.missing_readers() == []


def test_the_recorder_reports_the_writers_it_has_matched(graph, tmp_path):
    """The real recorder's status lists a stream once its reader matched the writer: the plant
    departs on it without a warning."""
    from rclpy.parameter import Parameter

    from metro_ato.nodes.recorder import Recorder
    plant = _gated_plant(graph, "recorder", 60.0)
    recorder = graph.add(Recorder(context=graph.context, parameter_overrides=[
        Parameter("output", value=str(tmp_path / "run.mcap"))]))
    try:
        graph.publish("train/depart", json_msg({"trip": 1}))
        assert graph.spin_until(lambda: plant.trips.departed, 10.0)
        assert plant.events == []
        assert {"/clock", "train/events", "train/state"} <= recorder.writers_matched
    finally:
        recorder.close()


def test_a_reader_of_the_same_name_in_another_namespace_is_not_the_peer(graph):
    """Another run's recorder (namespace /other) reading the absolute /clock does not stand
    for this run's recorder; once this namespace has one and it matched, nothing is missing."""
    from rclpy.node import Node

    from metro_ato.nodes.qos import publisher, subscription, unmatched_peers
    writer = graph.add(Node("train_plant", context=graph.context))
    pub = publisher(writer, "/clock")
    foreign = graph.add(Node("recorder", namespace="/other", context=graph.context))
    foreign.sub = subscription(foreign, "/clock", lambda m: None)
    assert graph.spin_until(lambda: pub.get_subscription_count() >= 1)
    assert unmatched_peers(writer, pub, ["recorder"]) == ["/clock: recorder"]
    local = graph.add(Node("recorder", context=graph.context))
    local.sub = subscription(local, "/clock", lambda m: None)
    assert graph.spin_until(lambda: not unmatched_peers(writer, pub, ["recorder"]))
    assert unmatched_peers(local, local.sub, ["train_plant"]) == []
