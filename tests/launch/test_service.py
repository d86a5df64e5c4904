"""Repeated trips through one running graph (a service): every trip arrives, nothing is lost
from the recording, nothing accumulates in the plant, and a trip repeats the first exactly."""
from __future__ import annotations

import pytest

import numpy as np

from metro_ato.recording.reader import RecordingReader

pytestmark = pytest.mark.dds  # every test here starts DDS participants


def test_trips_in_a_row(ros_context, tmp_path):
    from metro_ato.launch.scenario import Scenario
    from metro_ato.nodes.graph import GraphRun

    context, _ = ros_context
    mcap = tmp_path / "service.mcap"
    graph = GraphRun(Scenario(method="cruise"), context, str(mcap))
    outcomes, trips, published = [], [], 0
    try:
        plant = graph.nodes["train_plant"]
        for _ in range(2):
            outcomes.append(graph.run_trip())
            trips.append(np.array(plant.trips.trip.states))
            published += plant.trips.states_published
        received = dict(graph.nodes["recorder"].received)
    finally:
        graph.close()
    assert outcomes == ["arrived"] * 2
    # the plant holds one trip, and the second trip is the first one again (no noise: exact)
    assert len(trips[1]) == len(trips[0])
    np.testing.assert_array_equal(trips[1][:, 1:], trips[0][:, 1:])
    assert received["/train/state"] == published
    reader = RecordingReader(mcap)
    steps, clock = [], []
    for m in reader.messages(["/train/state", "/clock"]):
        if m.topic == "/clock":
            clock.append(m.msg.clock.sec * 10**9 + m.msg.clock.nanosec)
        else:
            steps.append(int(m.msg.data[0]))
    assert len(steps) == published and len(clock) == published
    assert np.all(np.diff(clock) > 0)  # /clock runs on across trips
    starts = [i for i in range(1, len(steps)) if steps[i] < steps[i - 1]]
    assert len(starts) == 1  # two trips, each counting its steps from its departure
