"""`run_ato.py --foxglove` and `replay.py --foxglove` with a client speaking foxglove.sdk.v1:
what the server advertises, that the decoded view is the recording, in simulated time, and that
clients (a reading one, a stuck one, one that leaves mid-run) change nothing in the run."""
from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import threading

import orjson
import pytest

from metro_ato.analysis.recorded_run import load_recorded_run
from metro_ato.analysis.report import tracking_result
from metro_ato.recording import RecordingReader
from metro_ato.recording.schema import type_definition
from metro_ato.view.layout import panels
from tests.conftest import REPO
from tests.view.ws_client import FoxgloveTestClient, in_thread

pytestmark = pytest.mark.dds  # every test here starts DDS participants

CRUISE = ("--method", "cruise", "--trip-time", "150", "--no-plots")
WATCHED = ["/view/train", "/train/state", "/view/line", "/view/events"]


def serve(script: str, args: list[str], clients) -> tuple[subprocess.CompletedProcess, list]:
    """Start `script` with --foxglove on any free port and --foxglove-wait, hand its URL to
    each of `clients` (run in threads), wait for the end; (the process's output, their
    results)."""
    proc = subprocess.Popen([sys.executable, script, *args, "--foxglove", "--foxglove-port",
                             "0", "--foxglove-wait"], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    url = None
    for line in proc.stdout:
        lines.append(line)
        found = re.search(r"serving on (ws://\S+)", line)
        if found:
            url = found.group(1)
            break
    assert url, "".join(lines) + proc.stderr.read()
    rest = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    rest.start()
    threads = [in_thread(client, url) for client in clients]
    try:
        proc.wait(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    rest.join(10)
    results = []
    for thread, out in threads:
        thread.join(30)
        if "error" in out:
            raise out["error"]
        results.append(out["result"])
    return subprocess.CompletedProcess(proc.args, proc.returncode, "".join(lines),
                                       proc.stderr.read()), results


def watcher(url: str):
    client = FoxgloveTestClient(url)
    client.subscribe(WATCHED)
    client.collect(timeout_s=240)
    return client


@pytest.fixture(scope="module")
def served_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("served")
    out, (client,) = serve("scripts/run_ato.py", ["--out", str(tmp), *CRUISE], [watcher])
    assert out.returncode == 0, out.stdout + out.stderr
    return tmp, client


@pytest.fixture(scope="module")
def served_recording(served_run):
    """The served run's recording, read once for the tests that only read it."""
    tmp, _ = served_run
    return load_recorded_run(str(tmp / "run.mcap"))


def records(client, topic="/view/train"):
    return [(t, orjson.loads(p)) for t, p in client.received.messages.get(topic, [])]


def core_kpis(run):
    """The core closed loop on the recorded profile: what an undisturbed lockstep run gives."""
    from metro_ato.control.closed_loop import run_closed_loop
    from metro_ato.control.registry import make_controller
    from metro_ato.model.tables import TrainTables
    from metro_ato.plant.train_plant import PlantParams, TrainPlant
    from metro_ato.safety import compute_safety_limits

    v, line = run.vehicle, run.line
    plant = TrainPlant(v, line, PlantParams(delay_s=0.8, lag_s=0.2, dt_s=0.01))
    controller = make_controller("atsmc-dob", 0.8, 0.2, 0.01, envelope=TrainTables(v, line))
    return run_closed_loop(run.profile, controller, plant,
                           limit=compute_safety_limits(v, line).safety).summary()


def test_the_server_advertises_the_contract_as_ros2_messages_and_the_view(served_run):
    _, client = served_run
    assert client.subprotocol == "foxglove.sdk.v1" and client.received.closed
    for name, type_name in (("/train/state", "std_msgs/msg/Float64MultiArray"),
                            ("/train/events", "std_msgs/msg/String"),
                            ("/clock", "rosgraph_msgs/msg/Clock")):
        channel = client.channels[name]
        assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == (
            "cdr", "ros2msg", type_name)
        assert channel["schema"] == type_definition(type_name).schema_text
    assert client.channels["/view/train"]["schemaEncoding"] == "jsonschema"
    layout_topics = set().union(*(p.topics for p in panels()))
    assert layout_topics <= set(client.channels)


def test_the_decoded_view_is_the_recording_in_simulated_time(served_run, served_recording):
    tmp, client = served_run
    run = served_recording
    state_time = {}
    recorded_state = {}
    for m in RecordingReader(tmp / "run.mcap").messages(["/train/state"], decode=False):
        step = round(load_row(m.data)[0])
        state_time[step], recorded_state[step] = m.log_time_ns, m.data
    states = {int(r[0]): r for r in run.states}
    commands = {}
    for r in run.commands:
        commands.setdefault(int(r[0]), r)
    shown = records(client)
    # at most 50 steps per wall second of a lockstep trip (--foxglove-max-hz's default there),
    # whole steps, the last one always
    assert 50 < len(shown) < 0.2 * len(states)
    for log_time, rec in shown:
        state, command = states[rec["step"]], commands[rec["step"]]
        assert log_time == state_time[rec["step"]]            # the recorder's log time
        assert [rec[f] for f in ("t_s", "s_m", "v_mps", "a_mps2", "traction_n")] == \
            state[[1, 2, 3, 4, 5]].tolist()
        assert (rec["command_fresh"], rec["a_cmd_mps2"], rec["v_ref_mps"]) == (
            1, command[2], command[4])
    # simulated time: the departure lead (T_d + 5 tau = 1.8 s) before t_s = 0, at any speed
    assert {round(t * 1e-9 - rec["t_s"], 6) for t, rec in shown} == {1.8}
    steps = [rec["step"] for _, rec in shown]
    assert steps == sorted(steps)
    final = shown[-1][1]
    summary = json.loads((tmp / "summary.json").read_text())
    # the trip's end is always shown: the state at the arrival status, and the last state (it
    # may come after the status, at standstill); the server's stop may cut the very last one
    assert final["step"] >= max(states) - 1 and final["v_mps"] == 0.0
    assert final["energy_kJ"] == pytest.approx(summary["kpis"]["energy_kJ"], rel=1e-9)
    cdr = client.received.messages["/train/state"]
    # each shown step's state was served too, but the trip's last ones (shown at its end)
    assert {round(load_row(data)[0]) for _, data in cdr} >= set(steps[:-2])
    assert all(data == recorded_state[round(load_row(data)[0])] and
               t == state_time[round(load_row(data)[0])] for t, data in cdr)
    assert client.received.times == sorted(client.received.times)
    assert summary["run"]["foxglove"]["failure"] is None


def test_latched_line_and_events_reach_the_client(served_run, served_recording):
    _, client = served_run
    (_, line), *_ = records(client, "/view/line")
    run = served_recording
    assert line["s_m"][0] == 0.0 and line["s_m"][-1] == run.safety_limit[-1, 0]
    assert None not in records(client, "/view/line")[-1][1]["plan_v_mps"]
    messages = [e["message"] for _, e in records(client, "/view/events")]
    assert "running: departed" in messages and messages[-1].startswith("arrived")


def load_row(data: bytes) -> tuple:
    from metro_ato.view.cdr import read_table
    return read_table(data).rows[0]


def test_a_stuck_client_and_one_that_leaves_mid_run_change_nothing(tmp_path):
    def stuck(url):   # subscribes to everything, never reads
        client = FoxgloveTestClient(url)
        client.subscribe(list(client.channels))
        return client

    def leaver(url):
        client = FoxgloveTestClient(url)
        client.subscribe(["/view/train", "/train/state"])
        client.collect(stop_after=100, timeout_s=120)
        client.close()
        return client

    out, (stuck_client, left) = serve("scripts/run_ato.py", ["--out", str(tmp_path), *CRUISE],
                                      [stuck, leaver])
    stuck_client.close()
    assert out.returncode == 0, out.stdout + out.stderr
    assert not left.received.closed and len(records(left)) > 0   # it left, the run went on
    run = load_recorded_run(str(tmp_path / "run.mcap"))
    graph, core = tracking_result(run).summary(), core_kpis(run)
    for key in ("energy_kJ", "avg_speed_error_mps", "max_speed_error_mps", "stop_error_m",
                "avg_jerk_mps3", "arrival_time_error_s", "min_safety_margin_mps"):
        assert graph[key] == pytest.approx(core[key], rel=1e-12, abs=1e-12), key
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["outcome"] == "arrived" and summary["steps_without_command"] == 0


def test_a_port_in_use_is_bad_input_and_starts_nothing(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        out = subprocess.run([sys.executable, "scripts/run_ato.py", "--out", str(tmp_path),
                              *CRUISE, "--foxglove", "--foxglove-port", str(port)],
                             cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.startswith(f"error: --foxglove: cannot serve on 127.0.0.1:{port}")
    assert len(out.stderr.splitlines()) == 1 and out.stdout == ""
    assert not (tmp_path / "run.mcap").exists()


def test_replay_serves_the_recording_with_the_same_view(served_run, served_recording):
    tmp, live = served_run
    out, (client,) = serve("scripts/replay.py", [str(tmp / "run.mcap"), "--rate", "20",
                                                 "--foxglove-max-hz", "0"], [watcher])
    assert out.returncode == 0, out.stdout + out.stderr
    live_by_step = {rec["step"]: (t, rec) for t, rec in records(live)}
    replayed = records(client)   # every step (a Python client on a loaded machine may lose some)
    assert len(replayed) > 0.5 * len(served_recording.states)
    common = [(t, rec) for t, rec in replayed if rec["step"] in live_by_step]
    assert len(common) > 0.5 * len(live_by_step)
    assert all(live_by_step[rec["step"]] == (t, rec) for t, rec in common)
