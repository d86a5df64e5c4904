"""Replay, rerun, a killed recording read with a warning, and one process per node."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from metro_ato.analysis.recorded_run import load_recorded_run
from metro_ato.analysis.report import tracking_result
from tests.conftest import REPO

pytestmark = pytest.mark.dds  # every test here starts DDS participants

# The recording starts at the first step of the departure lead: T_d + 5 tau = 0.8 + 5 x 0.2 s
# of run_ato's default train at 10 ms.
FIRST_LEAD_STEPS = 180
KPIS = ("energy_kJ", "avg_speed_error_mps", "max_speed_error_mps", "stop_error_m",
        "avg_jerk_mps3", "arrival_time_error_s")


def run_ato(tmp, *extra, timeout=240):
    """run_ato.py as a user runs it (a domain of its own, reserved by the launcher)."""
    return subprocess.run([sys.executable, "scripts/run_ato.py", "--out", str(tmp),
                           "--no-plots", *extra], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def cruise_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cruise")
    out = run_ato(tmp, "--method", "cruise", "--trip-time", "150")
    assert out.returncode == 0, out.stdout + out.stderr
    return tmp


@pytest.fixture(scope="module")
def cruise_recording(cruise_run):
    """The cruise run's recording, read once for the tests that only read it."""
    return load_recorded_run(str(cruise_run / "run.mcap"))


def test_launcher_writes_summary_and_recording(cruise_run):
    summary = json.loads((cruise_run / "summary.json").read_text())
    assert summary["outcome"] == "arrived"
    assert summary["scenario"]["method"] == "cruise"
    assert summary["scenario"]["trip_time_s"] == 150
    assert set(KPIS) <= set(summary["kpis"])
    assert summary["versions"]["rclpy"]
    assert summary["run"]["real_time_factor"] > 1.0
    assert summary["recording_counts"]["/train/state"] == summary["run"]["recorded"]["/train/state"]


def test_replay_reproduces_the_kpis(cruise_run, cruise_recording, ros_context):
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
    original, replayed = cruise_recording, load_recorded_run(str(copy))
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


def test_rerun_tracks_the_recorded_plan_with_another_controller(cruise_run, cruise_recording,
                                                                tmp_path):
    out = subprocess.run([sys.executable, "scripts/replay.py", str(cruise_run / "run.mcap"),
                          "--rerun", "--controller", "pid", "--out", str(tmp_path)], cwd=REPO,
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "warning" not in out.stderr, out.stderr
    rerun = load_recorded_run(str(tmp_path / "run.mcap"))
    original = cruise_recording
    assert rerun.control_status["controller"] == "pid"
    assert rerun.profile.as_dict() == original.profile.as_dict()  # the same recorded plan
    assert tracking_result(rerun).summary()["energy_kJ"] != pytest.approx(
        tracking_result(original).summary()["energy_kJ"], rel=1e-6)


def test_replay_and_report_read_a_killed_recording_with_a_warning(cruise_run, tmp_path):
    """A real trip's recording cut where a SIGKILL leaves it (mid-chunk, no footer)."""
    from tests.conftest import release_domain_id, reserve_test_domain

    data = (cruise_run / "run.mcap").read_bytes()
    cut = tmp_path / "killed.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    report = subprocess.run([sys.executable, "scripts/report.py", str(cut)], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stderr
    assert "warning:" in report.stderr and "truncated" in report.stderr
    assert "no arrival recorded (partial trip)" in report.stdout
    domain = reserve_test_domain()
    try:
        replay = subprocess.run([sys.executable, "scripts/replay.py", str(cut), "--max",
                                 "--domain-id", str(domain)], cwd=REPO, capture_output=True,
                                text=True, timeout=120)
    finally:
        release_domain_id(domain)
    assert replay.returncode == 0, replay.stderr
    assert "warning:" in replay.stdout + replay.stderr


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
    assert run.commands[0, 0] == -FIRST_LEAD_STEPS  # the controller tracked the plan by then
    assert "readers-missing" not in [e["event"] for e in run.events]
    assert summary["kpis"]["stop_error_m"] == pytest.approx(
        tracking_result(run).summary()["stop_error_m"])
