"""Each node: its default parameter file, its descriptors, and its clear errors."""
from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from tests.conftest import REPO

pytestmark = pytest.mark.dds  # every test here starts DDS participants

NODES = {
    "line_data_server": ("metro_ato.nodes.line_server", "LineDataServer"),
    "profile_planner": ("metro_ato.nodes.planner_node", "ProfilePlanner"),
    "tracking_controller": ("metro_ato.nodes.controller_node", "TrackingControllerNode"),
    "train_plant": ("metro_ato.nodes.plant_node", "TrainPlantNode"),
}


def node_class(name):
    from importlib import import_module
    module, cls = NODES[name]
    return getattr(import_module(module), cls)


@pytest.mark.parametrize("name", NODES)
def test_default_parameter_file_loads_and_matches(ros_context, name):
    context, _ = ros_context
    path = REPO / "msg_config" / f"{name}.yaml"
    expected = yaml.safe_load(path.read_text())[f"/**/{name}"]["ros__parameters"]
    node = node_class(name)(context=context,
                            cli_args=["--ros-args", "--params-file", str(path)])
    try:
        for key, value in expected.items():
            assert node.get_parameter(key).value == value, key
    finally:
        node.destroy_node()


def test_parameter_ranges_are_enforced(ros_context):
    from rclpy.parameter import Parameter
    context, _ = ros_context
    node = node_class("profile_planner")(context=context)
    try:
        bad = node.set_parameters([Parameter("trip_time_s", value=-5.0)])[0]
        assert not bad.successful
        wrong = node.set_parameters([Parameter("method", value="rr_abc")])[0]
        assert not wrong.successful and "did you mean 'rr-abc'" in wrong.reason
        good = node.set_parameters([Parameter("trip_time_s", value=153.0)])[0]
        assert good.successful
    finally:
        node.destroy_node()


def test_line_server_keeps_the_last_good_data(ros_context, tmp_path):
    from rclpy.parameter import Parameter
    context, _ = ros_context
    node = node_class("line_data_server")(context=context)
    try:
        bad = tmp_path / "bad.yaml"
        bad.write_text("format: metro_ato.line/1\n")
        result = node.set_parameters([Parameter("line_file", value=str(bad))])[0]
        assert not result.successful and str(bad) in result.reason
        assert node.get_parameter("line_file").value == ""
        assert node.published_count == 1 and node._current[0].length_m == 2045
    finally:
        node.destroy_node()


@pytest.mark.parametrize("module, args, fragment", [
    ("metro_ato.nodes.plant_node", ["-p", "delay_s:=-1.0"], "delay_s"),
    ("metro_ato.nodes.controller_node", ["-p", "controller:=lqr"], "controller"),
    ("metro_ato.nodes.line_server", ["-p", "line_file:=/nonexistent.yaml"], "/nonexistent.yaml"),
    ("metro_ato.nodes.recorder", [], "output"),
])
def test_a_node_started_with_bad_parameters_exits_2_with_the_reason(module, args, fragment):
    from tests.conftest import release_domain_id, reserve_test_domain
    domain = reserve_test_domain()
    try:
        out = subprocess.run([sys.executable, "-m", module, "--ros-args", *args], cwd=REPO,
                             capture_output=True, text=True, timeout=60,
                             env={**__import__("os").environ, "ROS_DOMAIN_ID": str(domain)})
    finally:
        release_domain_id(domain)
    assert out.returncode == 2, out.stdout + out.stderr
    assert fragment in out.stderr and "Traceback" not in out.stderr


def test_raw_publish_is_the_handles_publish_and_delivers(ros_context):
    from rclpy.node import Node

    from metro_ato.nodes.messages import RowCodec
    from metro_ato.nodes.qos import publisher, raw_publish, subscription
    from metro_ato.nodes.runtime import make_executor, spin_until

    context, _ = ros_context
    node = Node("raw_publish_test", context=context)
    executor = make_executor("events", context)
    try:
        pub = publisher(node, "train/command")
        send = raw_publish(pub)
        assert send != pub.publish   # rclpy's private handle is still there (pinned rclpy)
        codec = RowCodec("train/command")
        got = []
        subscription(node, "train/command", got.append, raw=True)
        executor.add_node(node)
        row = (7, 0.07, -0.5, 1.0, 2.0, 0.0)
        assert spin_until(executor, lambda: pub.get_subscription_count() == 1, 10.0, context)
        send(codec.encode_cdr(row))
        assert spin_until(executor, lambda: bool(got), 10.0, context)
        assert tuple(codec.decode_cdr(got[0])) == row
    finally:
        executor.shutdown()
        node.destroy_node()
