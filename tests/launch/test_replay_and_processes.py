"""Replay, rerun, one process per node, and two graphs side by side (issue 5)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from metro_ato.analysis.recorded_run import load_recorded_run
from metro_ato.analysis.report import tracking_result
from tests.conftest import REPO
from tests.conftest import release_domain_id, reserve_test_domain

# The recording starts at the first step of the departure lead: T_d + 5 tau = 0.8 + 5 x 0.2 s
# of run_ato's default train at 10 ms.
FIRST_LEAD_STEPS = 180
KPIS = ("energy_kJ", "avg_speed_error_mps", "max_speed_error_mps", "stop_error_m",
        "avg_jerk_mps3", "arrival_time_error_s")


def run_ato(tmp, *extra, domain=None, timeout=240):
    domain = reserve_test_domain() if domain is None else domain
    try:
        out = subprocess.run([sys.executable, "scripts/run_ato.py", "--out", str(tmp),
                              "--domain-id", str(domain), "--no-plots", *extra], cwd=REPO,
                             capture_output=True, text=True, timeout=timeout)
    finally:
        release_domain_id(domain)
    return out


@pytest.fixture(scope="module")
def cruise_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cruise")
    out = run_ato(tmp, "--method", "cruise", "--trip-time", "150")
    assert out.returncode == 0, out.stdout + out.stderr
    return tmp


def test_launcher_writes_summary_and_recording(cruise_run):
    summary = json.loads((cruise_run / "summary.json").read_text())
    assert summary["outcome"] == "arrived"
    assert summary["scenario"]["method"] == "cruise"
    assert summary["scenario"]["trip_time_s"] == 150
    assert set(KPIS) <= set(summary["kpis"])
    assert summary["versions"]["rclpy"]
    assert summary["run"]["real_time_factor"] > 1.0
    assert summary["recording_counts"]["/train/state"] == summary["run"]["recorded"]["/train/state"]


def test_replay_reproduces_the_kpis(cruise_run, ros_context):
    """Replay every recorded message into a fresh recorder; the copy gives the same KPIs."""
    from rclpy.parameter import Parameter

    from metro_ato.launch.replay import Replayer
    from metro_ato.nodes.recorder import Recorder
    from metro_ato.nodes.runtime import make_executor

    context, _ = ros_context
    copy = cruise_run / "replayed.mcap"
    recorder = Recorder(context=context, parameter_overrides=[
        Parameter("output", value=str(copy)), Parameter("use_sim_time", value=True)])
    replayer = Replayer(str(cruise_run / "run.mcap"), rate=None, context=context)
    executor = make_executor("events", context)
    executor.add_node(recorder)
    executor.add_node(replayer)
    try:
        for _ in range(200):  # discovery: every recorder subscription matched
            executor.spin_once(timeout_sec=0.02)
            if all(replayer.count_subscribers(t) >= 1 for t in replayer.topics):
                break
        more = True
        while more:  # one message, then spin until the recorder has taken it
            before = sum(recorder.received.values())
            more = replayer.step(1)
            for _ in range(100):
                if sum(recorder.received.values()) > before:
                    break
                executor.spin_once(timeout_sec=0.01)
        for _ in range(50):
            executor.spin_once(timeout_sec=0.02)
    finally:
        recorder.close()
        executor.shutdown()
        recorder.destroy_node()
        replayer.destroy_node()
    original, replayed = load_recorded_run(str(cruise_run / "run.mcap")), load_recorded_run(
        str(copy))
    assert replayed.counts == original.counts
    a, b = tracking_result(original).summary(), tracking_result(replayed).summary()
    for key in KPIS:
        assert b[key] == pytest.approx(a[key], rel=1e-12, abs=1e-12), key


def test_replay_cli_rejects_unknown_topics_and_bad_files(cruise_run, tmp_path):
    out = subprocess.run([sys.executable, "scripts/replay.py", str(cruise_run / "run.mcap"),
                          "--topics", "/nope", "--max"], cwd=REPO, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2 and "/nope" in out.stderr and "Traceback" not in out.stderr
    bad = tmp_path / "bad.mcap"
    bad.write_text("not an mcap")
    out = subprocess.run([sys.executable, "scripts/report.py", str(bad)], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "not an MCAP file" in out.stderr


def test_rerun_tracks_the_recorded_plan_with_another_controller(cruise_run, tmp_path):
    domain = reserve_test_domain()
    try:
        out = subprocess.run([sys.executable, "scripts/replay.py", str(cruise_run / "run.mcap"),
                              "--rerun", "--controller", "pid", "--out", str(tmp_path),
                              "--domain-id", str(domain)], cwd=REPO, capture_output=True,
                             text=True, timeout=240)
    finally:
        release_domain_id(domain)
    assert out.returncode == 0, out.stdout + out.stderr
    rerun = load_recorded_run(str(tmp_path / "run.mcap"))
    original = load_recorded_run(str(cruise_run / "run.mcap"))
    assert rerun.control_status["controller"] == "pid"
    assert rerun.profile.as_dict() == original.profile.as_dict()  # the same recorded plan
    assert tracking_result(rerun).summary()["energy_kJ"] != pytest.approx(
        tracking_result(original).summary()["energy_kJ"], rel=1e-6)


def test_one_process_per_node_completes_a_trip(tmp_path):
    out = run_ato(tmp_path, "--processes", "--method", "cruise")
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["outcome"] == "arrived" and summary["run"]["mode"] == "processes"
    assert all(code == 0 for code in summary["run"]["exit_codes"].values()), summary["run"]
    run = load_recorded_run(str(tmp_path / "run.mcap"))
    assert not run.truncated
    steps = run.states[:, 0]
    assert len(steps) == steps[-1] - steps[0] + 1  # every state recorded, none twice
    assert steps[0] == -FIRST_LEAD_STEPS  # ... from the first (the plant waits for the recorder)
    assert run.commands[0, 0] == -FIRST_LEAD_STEPS
    assert summary["kpis"]["stop_error_m"] == pytest.approx(
        tracking_result(run).summary()["stop_error_m"])


def test_two_graphs_in_different_domains_do_not_interfere(tmp_path):
    """Two trips at once with different trip times: each recording holds only its own."""
    domains = [reserve_test_domain(), reserve_test_domain()]
    procs = []
    try:
        for d, trip in zip(domains, ("147", "160")):
            procs.append(subprocess.Popen(
                [sys.executable, "scripts/run_ato.py", "--out", str(tmp_path / trip),
                 "--domain-id", str(d), "--method", "cruise", "--trip-time", trip,
                 "--no-plots"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True))
        outputs = [p.communicate(timeout=300)[0] for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        for d in domains:
            release_domain_id(d)
    assert [p.returncode for p in procs] == [0, 0], outputs
    for trip in ("147", "160"):
        run = load_recorded_run(str(tmp_path / trip / "run.mcap"))
        assert run.counts["/plan/profile"] == 1
        assert run.profile.running_time_s == pytest.approx(float(trip), abs=1.0)
        steps = run.states[:, 0]
        assert len(steps) == steps[-1] - steps[0] + 1 and steps[0] == -FIRST_LEAD_STEPS
        assert run.counts["/train/state"] == len(steps)
