"""The recorder node as its own process, stopped by SIGINT, SIGTERM or SIGKILL.

SIGINT and SIGTERM: the MCAP is complete (summary, footer) and holds every message published
before the signal. SIGKILL: everything up to the last flushed chunk reads back in order (that
replay.py and report.py read such a file: tests/launch/test_replay_and_processes.py).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from metro_ato.recording.reader import RecordingReader

pytestmark = pytest.mark.dds  # every test here starts DDS participants

CHUNK_BYTES = 4096  # small chunks: a SIGKILL loses at most one of them


def _start_recorder(domain: int, out: Path, log: Path) -> subprocess.Popen:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    with open(log, "w") as f:
        return subprocess.Popen(
            [sys.executable, "-m", "metro_ato.nodes.recorder", "--ros-args",
             "-p", f"output:={out}", "-p", f"chunk_size_bytes:={CHUNK_BYTES}"],
            env=env, stdout=f, stderr=subprocess.STDOUT, start_new_session=True)


def _publish_states(context, n: int) -> int:
    """Publish `n` train/state messages once the recorder has subscribed; returns n."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from metro_ato.nodes.messages import RowCodec
    from metro_ato.nodes.qos import publisher

    node = Node("state_source", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        pub = publisher(node, "train/state")
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() == 1, "the recorder never subscribed"
        settle = time.monotonic() + 0.5  # the match is seen here before the recorder has it
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
        codec = RowCodec("train/state")
        for k in range(n):
            pub.publish(codec.encode((k, k * 0.01, k * 0.1, 10.0, 0.0, 0.0, 0.0, 0.0, k * 0.1,
                                      10.0, 0.0)))
            if k % 100 == 99:
                executor.spin_once(timeout_sec=0.001)
                time.sleep(0.005)  # ~1000 messages per second of wall time
        time.sleep(1.0)  # let the last ones arrive
    finally:
        executor.shutdown()
        node.destroy_node()
    return n


def _steps(path: Path) -> list[int]:
    reader = RecordingReader(path)
    return [int(m.msg.data[0]) for m in reader.messages(["/train/state"])]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_finish_the_file_with_every_message(ros_context, tmp_path, signum):
    from rosbags.highlevel import AnyReader

    context, domain = ros_context
    out = tmp_path / "run.mcap"
    proc = _start_recorder(domain, out, tmp_path / "recorder.log")
    try:
        sent = _publish_states(context, 2000)
        proc.send_signal(signum)
        assert proc.wait(20) == 0, (tmp_path / "recorder.log").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
    reader = RecordingReader(out)
    assert not reader.truncated and not reader.warnings
    assert _steps(out) == list(range(sent))  # nothing lost, in order
    with AnyReader([out]) as bag:  # an independent reader needs the summary and footer
        assert sum(1 for c, *_ in bag.messages() if c.topic == "/train/state") == sent


def test_sigkill_keeps_everything_up_to_the_last_flushed_chunk(ros_context, tmp_path):
    context, domain = ros_context
    out = tmp_path / "run.mcap"
    proc = _start_recorder(domain, out, tmp_path / "recorder.log")
    try:
        sent = _publish_states(context, 3000)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader = RecordingReader(out)
    assert reader.truncated and "truncated" in reader.warnings[0]
    steps = _steps(out)
    assert steps == list(range(len(steps)))  # a prefix, in order, no gap
    per_chunk = CHUNK_BYTES // 100  # a state message takes ~130 bytes of chunk records
    assert sent - per_chunk * 2 <= len(steps) < sent

