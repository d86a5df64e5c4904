"""The Foxglove server without a graph: channels, schemas, latched data for late clients, time,
and what a failing view or an unusable port does. A client speaks `foxglove.sdk.v1`."""
from __future__ import annotations

import json
import socket
import time

import orjson
import pytest

from metro_ato.errors import MetroAtoError
from metro_ato.launch.live_view import contract_topics
from metro_ato.recording.schema import type_definition
from metro_ato.view.cdr import read_table
from metro_ato.view.server import FoxgloveView
from tests.view import messages as m
from tests.view.test_builder import LIMITS
from tests.view.ws_client import FoxgloveTestClient


def wait_subscribed(view, count: int, timeout_s: float = 10.0) -> None:
    """Until the server has taken `count` subscriptions (a subscribe message is not answered:
    messages forwarded before the server read it go nowhere)."""
    deadline = time.monotonic() + timeout_s
    while view.subscriptions < count:
        assert time.monotonic() < deadline, f"{view.subscriptions} of {count} subscriptions"
        time.sleep(0.01)


@pytest.fixture
def view():
    served = FoxgloveView(contract_topics(""), port=0, max_step_hz=0)
    try:
        yield served
    finally:
        served.close()


def test_every_contract_topic_is_a_cdr_channel_with_the_recorders_schema(view):
    client = FoxgloveTestClient(view.url)
    try:
        assert client.subprotocol == "foxglove.sdk.v1"
        assert "time" in client.server_info["capabilities"]
        topics = {t.name: t.type_name for t in contract_topics("")}
        assert set(client.channels) == set(topics) | {
            "/view/train", "/view/line", "/view/plan", "/view/events"} == set(view.topics)
        for name, type_name in topics.items():
            channel = client.channels[name]
            assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
            assert channel["schemaName"] == type_name
            assert channel["schema"] == type_definition(type_name).schema_text
        train = client.channels["/view/train"]
        assert (train["encoding"], train["schemaEncoding"]) == ("json", "jsonschema")
        assert "energy_kJ" in json.loads(train["schema"])["properties"]
        assert client.channels["/view/events"]["schemaName"] == "foxglove.Log"
    finally:
        client.close()


def test_a_late_client_gets_the_latched_data_then_the_stream_in_sim_time(view):
    # one serialization, compared as it was sent: rclpy leaves CDR's alignment padding
    # uninitialised, so two serializations of one message may differ in those bytes
    limits = m.table("line/safety_limit", LIMITS)
    view.forward("/line/safety_limit", limits, 1_000)
    view.forward("/plan/status", m.status({"state": "planning", "message": "a"}), 2_000)
    view.forward("/plan/status", m.status({"state": "ready", "message": "b"}), 3_000)
    client = FoxgloveTestClient(view.url)
    try:
        client.subscribe(["/line/safety_limit", "/view/line", "/plan/status", "/view/events",
                          "/view/train", "/train/state"])
        wait_subscribed(view, 6)
        client.collect(stop_after=6, timeout_s=10)   # what was there before the client came
        state = m.state(5, 100.2, 12.0, 2e5)
        view.forward("/clock", m.clock(1_050_000_000), 1_050_000_000)
        view.forward("/train/state", state, 1_050_000_000)
        view.forward("/train/command", m.command(5, 0.25, 100.0, 12.5), 1_050_000_000)
        got = client.collect(stop_after=2, timeout_s=10).messages
    finally:
        client.close()
    assert got["/line/safety_limit"] == [(1_000, limits)]
    assert [t for t, _ in got["/plan/status"]] == [2_000, 3_000]   # the status history
    assert [orjson.loads(p)["message"] for _, p in got["/view/events"]] == [
        "planning: a", "ready: b"]
    (line_time, line), = got["/view/line"]
    assert line_time == 1_000 and orjson.loads(line)["safety_mps"] == [18.0, 18.0, 13.0, 13.0]
    assert got["/train/state"] == [(1_050_000_000, state)]   # unchanged bytes, sim time
    (train_time, train), = got["/view/train"]
    record = orjson.loads(train)
    assert train_time == 1_050_000_000
    assert (record["step"], record["v_ref_mps"], record["safety_limit_mps"]) == (5, 12.5, 13.0)
    assert 1_050_000_000 in client.received.times


def test_at_most_max_step_hz_steps_are_served_whole_and_the_last_one_always():
    view = FoxgloveView(contract_topics(""), port=0, max_step_hz=5)
    client = FoxgloveTestClient(view.url)
    try:
        client.subscribe(["/view/train", "/train/state", "/train/command"])
        wait_subscribed(view, 3)
        for k in range(3000):   # a fast lockstep: far more steps than 5 per wall second
            view.forward("/train/state", m.state(k, 0.01 * k, 1.0), k)
            view.forward("/train/command", m.command(k, 0.0, 0.01 * k, 1.0), k)
        view.forward("/train/status", m.status({"state": "arrived", "message": ""}), 3000)
        got = client.collect(timeout_s=1.0).messages
    finally:
        client.close()
        view.close()
    shown = [orjson.loads(p)["step"] for _, p in got["/view/train"]]
    states = [round(read_table(d).rows[0][0]) for _, d in got["/train/state"]]
    commands = [round(read_table(d).rows[0][0]) for _, d in got["/train/command"]]
    assert shown[0] == 0 and shown[-1] == 2999 and len(shown) < 50
    assert states == commands == shown[:-1]   # whole steps; the last one: its view only


def test_a_view_that_fails_stops_alone_and_says_so(view, capsys):
    def broken(*_args):
        raise RuntimeError("bug")
    view.builder.reader = lambda topic: broken
    view.forward("/train/state", m.state(0, 0.0, 0.0), 0)
    view.forward("/train/state", m.state(1, 0.0, 0.0), 1)
    assert view.failure == "RuntimeError: bug"
    assert capsys.readouterr().err.count("the Foxglove view stopped") == 1


def test_a_client_that_never_reads_costs_the_run_nothing_but_its_own_messages(view):
    """Its queue overflows and loses the oldest; forward never blocks, others are served."""
    stuck = FoxgloveTestClient(view.url)
    stuck.subscribe(list(stuck.channels))
    wait_subscribed(view, len(stuck.channels))
    for k in range(20_000):
        view.forward("/train/state", m.state(k, 0.01 * k, 1.0), k)
        view.forward("/train/command", m.command(k, 0.0, 0.01 * k, 1.0), k)
    fresh = FoxgloveTestClient(view.url)
    try:
        fresh.subscribe(["/view/train"])
        wait_subscribed(view, len(stuck.channels) + 1)
        view.forward("/train/state", m.state(20_000, 200.0, 1.0), 20_000)
        view.forward("/train/command", m.command(20_000, 0.0, 200.0, 1.0), 20_000)
        got = fresh.collect(stop_after=1, timeout_s=10).messages
        assert orjson.loads(got["/view/train"][0][1])["step"] == 20_000
    finally:
        fresh.close()
        stuck.close()


def test_a_port_in_use_is_a_clear_error():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(MetroAtoError, match=f"cannot serve on 127.0.0.1:{port}.*"
                           "another --foxglove-port"):
            FoxgloveView(contract_topics(""), port=port)
