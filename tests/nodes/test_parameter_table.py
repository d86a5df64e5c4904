"""One parameter source: the nodes' declarations, the launcher's Scenario and options, the
params files of msg_config/ and the tables of docs/NODES.md all come from nodes/parameters.py;
these tests fail when any of them drifts from the table."""
from __future__ import annotations

import pytest

from metro_ato.launch.options import TABLE_OPTIONS, build_parser, scenario_from
from metro_ato.launch.scenario import Scenario, node_parameters, scenario_parameters
from metro_ato.nodes.parameters import NODES, defaults, render_markdown_table, render_params_file
from tests.conftest import REPO


@pytest.mark.parametrize("node", list(NODES))
def test_the_params_files_are_the_table(node):
    path = REPO / "msg_config" / f"{node}.yaml"
    assert path.read_text() == render_params_file(node), (
        f"{path} drifted from metro_ato/nodes/parameters.py: run scripts/write_node_docs.py")


def test_docs_show_every_node_table():
    text = (REPO / "docs" / "NODES.md").read_text()
    for node in NODES:
        assert render_markdown_table(node) in text, (
            f"docs/NODES.md: the parameter table of {node} drifted from nodes/parameters.py "
            "(scripts/write_node_docs.py rewrites it)")


@pytest.mark.parametrize("node", list(NODES))
def test_each_node_declares_exactly_the_table(ros_context, tmp_path, node):
    from importlib import import_module

    from rclpy.parameter import Parameter

    context, _ = ros_context
    spec = NODES[node]
    overrides = [Parameter("output", value=str(tmp_path / "x.mcap"))] if node == "recorder" else []
    instance = getattr(import_module(spec.module), spec.class_name)(
        context=context, parameter_overrides=overrides)
    try:
        declared = {name for name in instance._parameters if name != "use_sim_time"}
        assert declared == {p.name for p in spec.parameters}
        for p in spec.parameters:
            descriptor = instance.describe_parameter(p.name)
            assert descriptor.read_only == p.read_only, p.name
            if p.low is not None and p.type is float:
                r = descriptor.floating_point_range[0]
                assert (r.from_value, r.to_value) == (p.low, p.high), p.name
            if p.low is not None and p.type is int:
                r = descriptor.integer_range[0]
                assert (r.from_value, r.to_value) == (p.low, p.high), p.name
            if node != "recorder" or p.name != "output":
                assert instance.get_parameter(p.name).value == p.default, p.name
    finally:
        if hasattr(instance, "close"):
            instance.close()
        instance.destroy_node()


def test_the_scenario_defaults_are_the_nodes_defaults():
    params = node_parameters(Scenario(), "x.mcap")
    for node, values in params.items():
        table = defaults(node)
        launcher_set = {"run_id", "output", "command_readers", "departure_readers"}
        for name, value in values.items():
            if name not in launcher_set and name != "use_sim_time":
                assert value == table[name], (node, name)


def test_run_ato_options_take_their_defaults_and_ranges_from_the_table():
    parser = build_parser()
    args = parser.parse_args([])
    scenario = scenario_from(args)
    for field in TABLE_OPTIONS:
        params = [p for _, p in scenario_parameters()[field]]
        assert getattr(args, field) == params[0].default, field
        assert getattr(scenario, field) == params[0].default, field
        for p in params:
            if p.high is not None and p.type in (int, float):
                flag = TABLE_OPTIONS[field][0]
                with pytest.raises(SystemExit):
                    parser.parse_args([flag, str(p.high * 2 + 1)])
        if params[0].choices:
            with pytest.raises(SystemExit):
                parser.parse_args([TABLE_OPTIONS[field][0], params[0].choices[0] + "x"])


def test_run_ato_help_loads_no_ros_and_shows_the_table(capsys):
    import subprocess
    import sys

    code = ("import sys; from metro_ato.launch.options import build_parser\n"
            "try:\n    build_parser().parse_args(['--help'])\nexcept SystemExit:\n    pass\n"
            "print('rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("False")   # no ROS loaded for --help
    assert "true minus nominal resistance [%] ([-100, 400]; default 0.0)" in out.stdout


def test_a_scenario_field_feeds_every_node_parameter_that_names_it():
    scenario = Scenario(delay_s=1.1, lag_s=0.35, seed=9)
    params = node_parameters(scenario, None)
    assert params["tracking_controller"]["delay_s"] == params["train_plant"]["delay_s"] == 1.1
    assert params["tracking_controller"]["lag_s"] == params["train_plant"]["lag_s"] == 0.35
    assert params["profile_planner"]["seed"] == params["train_plant"]["seed"] == 9
    assert "recorder" not in params
