"""Bad ROS parameters of every node: at start-up (`--ros-args -p name:=value`, `--params-file`)
the node's `main(args)` returns 2 after one line `error: ...` naming the parameter, the value
and what is allowed; at runtime the line data server rejects a bad change and keeps serving
its last good data.

Start-up cases run `main` in-process (every case fails in the node's constructor, before any
spinning); a few run as processes to show the exit status and the absence of a traceback.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from importlib import import_module

import pytest
import yaml

from metro_ato.io import DEFAULT_LINE
from tests.conftest import REPO, TTOBENCH

pytestmark = pytest.mark.dds  # every test here starts DDS participants

MODULES = {
    "line_data_server": "metro_ato.nodes.line_server",
    "profile_planner": "metro_ato.nodes.planner_node",
    "tracking_controller": "metro_ato.nodes.controller_node",
    "train_plant": "metro_ato.nodes.plant_node",
    "recorder": "metro_ato.nodes.recorder",
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad_parameters")
    line = yaml.safe_load(open(DEFAULT_LINE))
    paths = {"bad_line": d / "bad_line.yaml", "long_line": d / "long_line.yaml",
             "txt": d / "train.txt", "existing": d / "existing.mcap",
             "bad_json": d / "train.json", "wrong_type": d / "wrong_type.yaml",
             "out_of_range": d / "out_of_range.yaml", "bad_yaml": d / "bad_yaml.yaml",
             "list_yaml": d / "list.yaml", "new_mcap": d / "new.mcap"}
    paths["bad_line"].write_text(yaml.safe_dump(dict(line, length=-5)))
    paths["long_line"].write_text(yaml.safe_dump(dict(line, length=1e12)))
    paths["txt"].write_text("mass: 1\n")
    paths["existing"].write_text("an earlier recording")
    paths["bad_json"].write_text('{"mass": {"unit": "kg", "value": ')
    paths["wrong_type"].write_text("/**:\n  ros__parameters:\n    dt_s: fast\n")
    paths["out_of_range"].write_text("/**:\n  ros__parameters:\n    delay_s: 50.0\n")
    paths["bad_yaml"].write_text("/**:\n  ros__parameters: [1, 2\n")
    paths["list_yaml"].write_text("- 1\n- 2\n")
    return {k: str(v) for k, v in paths.items()}


@pytest.fixture
def node_main(monkeypatch, capfd):
    """Run `<node>.main(args)` in-process on a reserved domain; (status, stderr). The node's
    signal handlers are put back afterwards."""
    from tests.conftest import release_domain_id, reserve_test_domain
    domain = reserve_test_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def run(node, args):
        status = import_module(MODULES[node]).main([node, "--ros-args", *args])
        return status, capfd.readouterr().err
    try:
        yield run
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)
        release_domain_id(domain)


def assert_one_line_error(status, err, fragments):
    assert status == 2, err
    assert "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: "), err
    for fragment in fragments:
        assert fragment in last, err


# (node, arguments after --ros-args, fragments of the error line); {name} = files[name]
STARTUP_CASES = [
    ("line_data_server", ["-p", "from_stop:=-1"],
     ["from_stop", "out of range", "Min: 0"]),
    ("line_data_server", ["-p", "from_stop:=3"], ["field 'stops'", "the file has 2 stops"]),
    ("line_data_server", ["-p", "to_stop:=0"], ["field 'stops'", "<from 0 to 0>"]),
    ("line_data_server", ["-p", "to_stop:=-5"], ["to_stop", "out of range", "Min: -1"]),
    ("line_data_server", ["-p", "line_file:={bad_line}"],
     ["bad_line.yaml: field 'length': -5.0 is not allowed: expected a number > 0"]),
    ("line_data_server", ["-p", "line_file:={long_line}"],
     ["long_line.yaml: field 'length'", "a line of at most 200000 m"]),
    ("line_data_server", ["-p", "train_file:={txt}"], ["train.txt", "a .yaml/.yml project file"]),
    ("line_data_server", ["-p", "train_file:={bad_json}"], ["train.json", "invalid JSON"]),
    ("line_data_server", ["-p", "regenerative_braking:=maybe"],
     ["line_data_server.regenerative_braking = 'maybe' is not allowed: expected true or "
      "false"]),
    ("line_data_server", ["-p", "receptivity:=2.0"],
     ["line_data_server.receptivity = 2.0 is not allowed: expected a share in [0, 1]"]),
    ("line_data_server", ["-p", "from_stop:=one"],
     ["line_data_server.from_stop = 'one' is not allowed: expected a stop index (integer)"]),
    ("line_data_server", ["-p", "line_file:=3"],
     ["line_data_server.line_file = 3 is not allowed: expected a bundled name or a file path "
      "(string)"]),
    ("profile_planner", ["-p", "method:=rr_abc"],
     ["profile_planner.method = 'rr_abc' is not allowed", "did you mean 'rr-abc'"]),
    ("profile_planner", ["-p", "objective:=electrical"],
     ["profile_planner.objective = 'electrical' is not allowed", "traction, net"]),
    ("profile_planner", ["-p", "trip_time_s:=0.5"], ["trip_time_s", "out of range", "Min: 1.0"]),
    ("profile_planner", ["-p", "trip_time_s:=.nan"], ["trip_time_s", "value: nan"]),
    ("profile_planner", ["-p", "seed:=0"], ["seed", "out of range", "Min: 1"]),
    ("profile_planner", ["-p", "budget:=-1"], ["budget", "out of range"]),
    ("profile_planner", ["-p", "traction_share:=0.2"], ["traction_share", "Min: 0.5"]),
    ("profile_planner", ["-p", "speed_margin_mps:=9.0"], ["speed_margin_mps", "Max: 5.0"]),
    ("tracking_controller", ["-p", "controller:=lqr"], ["controller", "'lqr'", "atsmc-dob"]),
    ("tracking_controller", ["-p", "dt_s:=0.0"], ["dt_s", "out of range", "Min: 0.001"]),
    ("tracking_controller", ["-p", "dt_s:=2.0"], ["dt_s", "Max: 1.0"]),
    ("tracking_controller", ["-p", "delay_s:=-1.0"], ["delay_s", "out of range"]),
    ("tracking_controller", ["-p", "delay_s:=.inf"], ["delay_s", "value: inf"]),
    ("tracking_controller", ["-p", "lag_s:=0.0"],
     ["lag_s = 0.0 is not allowed: expected a lag time constant tau > 0 s"]),
    ("tracking_controller", ["-p", "dt_s:=fast"], ["dt_s", "expecting type 'DOUBLE'"]),
    ("tracking_controller", ["-p", "state_timeout_s:=-1.0"], ["state_timeout_s", "Min: 0.0"]),
    ("tracking_controller", ["-p", "fault_state_drop_rate:=1.5"],
     ["fault_state_drop_rate", "Max: 0.99"]),
    ("train_plant", ["-p", "command_timeout_s:=0.0"], ["command_timeout_s", "Min: 0.001"]),
    ("train_plant", ["-p", "watchdog_brake_mps2:=5.0"], ["watchdog_brake_mps2", "Max: 2.0"]),
    ("train_plant", ["-p", "fault_command_spike_s:=-1.0"], ["fault_command_spike_s", "Min: 0.0"]),
    ("train_plant", ["-p", "dt_s:=0.0"], ["dt_s", "out of range"]),
    ("train_plant", ["-p", "dt_s:=1"], ["dt_s", "of type 'INTEGER', expecting type 'DOUBLE'"]),
    ("train_plant", ["-p", "mass_error_pct:=500.0"], ["mass_error_pct", "Max: 100.0"]),
    ("train_plant", ["-p", "resistance_error_pct:=-150.0"], ["resistance_error_pct", "Min: -100"]),
    ("train_plant", ["-p", "seed:=-1"], ["seed", "out of range"]),
    ("train_plant", ["-p", "rate:=-1.0"], ["rate", "out of range"]),
    ("train_plant", ["-p", "speed_noise_std_mps:=.nan"], ["speed_noise_std_mps", "value: nan"]),
    ("train_plant", ["-p", "dwell_s:=1000.0"], ["dwell_s", "Max: 600.0"]),
    ("train_plant", ["--params-file", "{wrong_type}"], ["dt_s", "'fast' of type 'STRING'"]),
    ("train_plant", ["--params-file", "{out_of_range}"], ["delay_s", "value: 50.0"]),
    ("recorder", [], ["recorder: parameter 'output' = '' is not allowed"]),
    ("recorder", ["-p", "output:={existing}"], ["existing.mcap: already exists"]),
    ("recorder", ["-p", "output:=/nonexistent_dir/run.mcap"],
     ["/nonexistent_dir/run.mcap: directory /nonexistent_dir does not exist"]),
    ("recorder", ["-p", "output:={new_mcap}", "-p", "chunk_size_bytes:=-1"],
     ["chunk_size_bytes", "out of range", "Min: 1024"]),
    ("recorder", ["-p", "output:={new_mcap}", "-p", "chunk_size_bytes:=big"],
     ["chunk_size_bytes", "expecting type 'INTEGER'"]),
]


def _fill(items, files):
    return [x.format(**files) if "{" in x else x for x in items]


@pytest.mark.parametrize("node, args, fragments", STARTUP_CASES,
                         ids=[f"{c[0]}:{' '.join(c[1])[-40:]}" for c in STARTUP_CASES])
def test_a_node_with_a_bad_start_up_parameter_exits_2(node, args, fragments, files, node_main):
    status, err = node_main(node, _fill(args, files))
    assert_one_line_error(status, err, _fill(fragments, files))
    assert not os.path.exists(files["new_mcap"])  # no recorder began a file


def _process(node, args, timeout=30):
    from tests.conftest import release_domain_id, reserve_test_domain
    domain = reserve_test_domain()
    try:
        return subprocess.run([sys.executable, "-m", MODULES[node], "--ros-args", *args],
                              cwd=REPO, capture_output=True, text=True, timeout=timeout,
                              env={**os.environ, "ROS_DOMAIN_ID": str(domain)})
    finally:
        release_domain_id(domain)


def test_as_a_process_a_bad_params_file_exits_2_without_a_traceback(files):
    out = _process("tracking_controller", ["--params-file", files["wrong_type"]])
    assert_one_line_error(out.returncode, out.stderr, ["dt_s", "expecting type 'DOUBLE'"])


@pytest.mark.parametrize("args", [["--params-file", "{bad_yaml}"],
                                  ["--params-file", "{list_yaml}"],
                                  ["--params-file", "/nonexistent/params.yaml"],
                                  ["-p", "dt_s=0.01"]],
                         ids=["invalid-yaml", "a-list", "missing-file", "no-:="])
def test_an_unparsable_params_file_or_rule_exits_2(args, files):
    out = _process("train_plant", _fill(args, files))
    assert_one_line_error(out.returncode, out.stderr, ["params"])


def test_planner_rejects_an_unknown_speed_limit_at_start_up():
    try:
        out = _process("profile_planner", ["-p", "speed_limit:=ebi"])
    except subprocess.TimeoutExpired:
        pytest.fail("the planner started with speed_limit 'ebi'")
    assert_one_line_error(out.returncode, out.stderr, ["speed_limit", "'ebi'"])


# -- runtime changes on the line data server: rejected, the last good data stay served --------
@pytest.fixture
def server_and_listener(ros_context):
    """The line data server and a node that collects what it publishes on line/description."""
    from rclpy.node import Node

    from metro_ato.nodes.line_server import LineDataServer
    from metro_ato.nodes.qos import subscription
    from metro_ato.nodes.runtime import make_executor
    context, _ = ros_context
    server = LineDataServer(context=context)
    listener = Node("listener", context=context)
    received = []
    listener.sub = subscription(listener, "line/description", lambda m: received.append(m.data))
    executor = make_executor("single", context)
    executor.add_node(server)
    executor.add_node(listener)

    def spin_until(done, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return done()
    try:
        yield server, received, spin_until
    finally:
        executor.shutdown()
        listener.destroy_node()
        server.destroy_node()


def test_line_server_rejects_bad_changes_and_keeps_serving_the_last_good_data(
        server_and_listener, files):
    from rclpy.parameter import Parameter
    server, received, spin_until = server_and_listener
    assert spin_until(lambda: len(received) == 1)
    bad_changes = [
        ([Parameter("line_file", value=files["bad_line"])], "field 'length': -5"),
        ([Parameter("line_file", value=files["long_line"])], "a line of at most 200000 m"),
        ([Parameter("train_file", value=files["bad_json"])], "invalid JSON"),
        ([Parameter("train_file", value=files["txt"])], "a .yaml/.yml project file"),
        ([Parameter("to_stop", value=4)], "the file has 2 stops"),
        ([Parameter("from_stop", value=-2)], "from_stop"),
        ([Parameter("line_file", value=5)], "line_file = 5 is not allowed: expected a bundled name or a file path"),
        ([Parameter("regenerative_braking", value="no")],
         "regenerative_braking = 'no' is not allowed: expected true or false"),
        ([Parameter("to_stop", value=2.5)], "to_stop = 2.5 is not allowed"),
        ([Parameter("receptivity", value=1.5)],
         "receptivity = 1.5 is not allowed: expected a share in [0, 1], or -1"),
        ([Parameter("auxiliary_power_kw", value=-3.0)],
         "auxiliary_power_kw = -3.0 is not allowed: expected a power >= 0 kW, or -1"),
    ]
    for params, fragment in bad_changes:
        result = server.set_parameters(params)[0]
        assert not result.successful and fragment in result.reason, (params, result.reason)
    assert server.get_parameter("line_file").value == ""
    assert server.get_parameter("to_stop").value == -1
    assert server.published_count == 1 and server._current[0].length_m == 2045
    # a good change after the bad ones is served; nothing bad was ever published
    track = str(TTOBENCH / "tracks" / "CH_Stadelhofen_Altstetten.json")
    ok = server.set_parameters_atomically([Parameter("line_file", value=track),
                                           Parameter("train_file", value=str(
                                               TTOBENCH / "trains" / "CH_Stadler_FLIRT_TPF.json"))])
    assert ok.successful, ok.reason
    assert spin_until(lambda: len(received) == 2)
    spin_until(lambda: False, 0.3)  # nothing else arrives
    lengths = [yaml.safe_load(text)["length"] for text in received]
    assert lengths == [2045.0, 1690.0] and server.published_count == 2
