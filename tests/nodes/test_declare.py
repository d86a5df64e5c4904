"""A node's answer to a change of its parameters (`declare.accept_settings`), without a node:
all of a change taken, or none, with the reason naming the closest choice."""
from __future__ import annotations

from rclpy.parameter import Parameter

from metro_ato.nodes.declare import accept_settings
from metro_ato.nodes.parameters import defaults


def test_a_change_is_taken_whole_or_refused_whole():
    settings = defaults("profile_planner")
    before = dict(settings)
    refused = accept_settings("profile_planner", settings, [
        Parameter("trip_time_s", value=150.0), Parameter("method", value="rr_abc")])
    assert not refused.successful and "did you mean 'rr-abc'" in refused.reason
    assert settings == before
    taken = accept_settings("profile_planner", settings, [
        Parameter("trip_time_s", value=150.0), Parameter("method", value="cruise"),
        Parameter("use_sim_time", value=True)])   # not one of the node's settings: left alone
    assert taken.successful
    assert settings == {**before, "trip_time_s": 150.0, "method": "cruise"}
