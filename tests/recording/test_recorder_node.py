"""The recorder node's times: publish time = the DDS source timestamp on the wall clock, under
both executors; on sim time log and publish time = the /clock just received, and the clock
listeners (the one-process graph's shared sim time) get every /clock."""
from __future__ import annotations

import time

import pytest

from metro_ato.recording import read_recording

pytestmark = pytest.mark.dds  # every test here starts DDS participants


def _record(context, tmp_path, executor_kind: str, sim_time: bool, publish):
    """A recorder and a publisher node on one executor; `publish(node)` sends the messages and
    returns how many the recorder must receive. Returns (recorder.received, listener calls,
    the recorded messages)."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from metro_ato.nodes.recorder import Recorder
    from metro_ato.nodes.runtime import make_executor

    path = tmp_path / "run.mcap"
    recorder = Recorder(context=context, parameter_overrides=[
        Parameter("output", value=str(path)), Parameter("use_sim_time", value=sim_time)])
    heard: list[int] = []
    recorder.clock_listeners.append(heard.append)
    sender = Node("sender", context=context)
    executor = make_executor(executor_kind, context)
    executor.add_node(recorder)
    executor.add_node(sender)
    try:
        expected = publish(sender, executor, recorder)
        deadline = time.monotonic() + 10.0
        while sum(recorder.received.values()) < expected and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        received = dict(recorder.received)
    finally:
        recorder.close()
        executor.shutdown()
        sender.destroy_node()
        recorder.destroy_node()
    return received, heard, list(read_recording(path))


def _wait_matched(executor, publisher) -> None:
    deadline = time.monotonic() + 10.0
    while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert publisher.get_subscription_count() >= 1


@pytest.mark.parametrize("executor_kind", ["events", "single"])
def test_wall_clock_recording_keeps_the_source_timestamp(ros_context, tmp_path, executor_kind):
    from std_msgs.msg import Float64

    from metro_ato.nodes.qos import publisher

    sent_ns = []

    def publish(node, executor, _recorder):
        pub = publisher(node, "plan/request")
        _wait_matched(executor, pub)
        for k in range(5):
            sent_ns.append(time.time_ns())
            pub.publish(Float64(data=140.0 + k))
            time.sleep(0.002)
        return 5

    received, _, messages = _record(ros_context[0], tmp_path, executor_kind, False, publish)
    assert received["/plan/request"] == 5
    requests = [m for m in messages if m.topic == "/plan/request"]
    assert [m.msg.data for m in requests] == [140.0 + k for k in range(5)]
    for sent, message in zip(sent_ns, requests):
        # sent just before publish(); received after it: the DDS source timestamp in between
        assert sent <= message.publish_time_ns <= message.log_time_ns
        assert message.publish_time_ns != message.log_time_ns
        assert message.log_time_ns - sent < 1_000_000_000


def test_sim_time_recording_uses_the_clock_and_tells_the_listeners(ros_context, tmp_path):
    from std_msgs.msg import Float64

    from metro_ato.nodes.messages import clock_cdr
    from metro_ato.nodes.qos import publisher

    times = [10_000_000 * k for k in range(1, 6)]

    def publish(node, executor, recorder):
        clock = publisher(node, "/clock")
        request = publisher(node, "plan/request")
        _wait_matched(executor, clock)
        _wait_matched(executor, request)
        for t in times:
            clock.publish(clock_cdr(t))
            # one message after each tick, received once the tick was taken
            deadline = time.monotonic() + 5.0
            while recorder.received["/clock"] < times.index(t) + 1 \
                    and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            request.publish(Float64(data=t / 1e9))
        return 2 * len(times)

    received, heard, messages = _record(ros_context[0], tmp_path, "events", True, publish)
    assert received["/clock"] == len(times) and received["/plan/request"] == len(times)
    assert heard == times
    clocks = [m for m in messages if m.topic == "/clock"]
    requests = [m for m in messages if m.topic == "/plan/request"]
    assert [m.log_time_ns for m in clocks] == times
    assert [m.log_time_ns for m in requests] == times
    assert all(m.publish_time_ns == m.log_time_ns for m in clocks + requests)
