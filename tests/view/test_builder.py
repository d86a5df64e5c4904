"""The decoded view from the run's messages: pairing, energy, limits, trips, events, bad input."""
from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, String

from metro_ato.metrics import traction_energy_j
from metro_ato.safety.limits import SpeedCurve
from metro_ato.view.builder import REORDER_STEPS, ViewBuilder, limit_at
from metro_ato.view.cdr import TableReader, read_clock_ns, read_string, read_table
from metro_ato.view.topics import TRAIN_FIELDS, view_topics
from tests.view import messages as m

LIMITS = [[0.0, 20.0, 19.0, 18.0], [100.0, 20.0, 19.0, 18.0], [100.5, 15.0, 14.0, 13.0],
          [300.0, 15.0, 14.0, 13.0]]


def feed_all(builder, items):
    out = []
    for topic, data, t in items:
        out += builder.feed(topic, data, t) or []
    return out


def trains(outputs):
    return [payload for topic, payload, _ in outputs or () if topic == "/view/train"]


def test_tables_read_as_rclpy_serialized_them():
    msg = m.table("line/safety_limit", LIMITS)
    table = read_table(msg)
    assert table.rows_label == f"rows@{m.RUN_ID}"
    assert table.fields == ("s_m", "fixed_mps", "ebi_mps", "safety_mps")
    assert [list(r) for r in table.rows] == LIMITS
    reader = TableReader("train/state")
    first, second = m.state(3, 10.0, 5.0, 1e5), m.state(4, 10.05, 5.01, 9e4)
    assert reader.row(first)[:4] == (3.0, 0.03, 10.0, 5.0)
    assert reader.row(second) == read_table(second).rows[0]   # the prefix path
    with pytest.raises(Exception, match="2 rows are not allowed"):
        reader.row(m.table("train/state", [[0] * 11, [1] * 11]))
    assert read_string(m.text("Zhuomashan → Heluobu")) == "Zhuomashan → Heluobu"
    assert read_clock_ns(m.clock(12_340_000_000)) == 12_340_000_000


def test_malformed_cdr_is_a_clear_error():
    good = m.state(1, 0.0, 0.0)
    for data, text in ((b"\x01\x02", "CDR header"), (good[:30], "does not fit"), (good[:-4], "do not fit"),
                       (serialize_message(String(data="x")), "does not fit|ends inside")):
        with pytest.raises(Exception, match=text):
            read_table(data)
    odd = Float64MultiArray(data=[1.0, 2.0])   # no layout at all
    with pytest.raises(Exception, match="not allowed: expected rows x fields"):
        read_table(serialize_message(odd))


def test_each_state_waits_for_its_command_and_gets_its_values():
    b = ViewBuilder()
    out = feed_all(b, [("/train/state", m.state(0, 0.0, 0.0), 100),
                       ("/clock", m.clock(100), 100)])
    assert trains(out) == []
    out = b.feed("/train/command", m.command(0, 0.8, 0.01, 0.2, 1.0), 100)
    (record,) = trains(out)
    assert out[0][2] == 100   # the state's log time
    assert record["command_fresh"] == 1 and record["a_cmd_mps2"] == 0.8
    assert record["v_ref_mps"] == 0.2 and record["command_status"] == 1.0
    assert record["speed_error_mps"] == pytest.approx(-0.2)
    assert record["position_error_m"] == pytest.approx(-0.01)
    assert set(record) == set(TRAIN_FIELDS) - {"safety_limit_mps", "line_limit_mps", "ebi_mps",
                                               "margin_mps"}


def test_a_state_without_command_goes_out_later_with_the_command_in_force():
    b = ViewBuilder()
    feed_all(b, [("/train/state", m.state(0, 0.0, 0.0), 0),
                 ("/train/command", m.command(0, 0.5, 0.0, 0.1), 0)])
    shown = []
    for k in range(1, REORDER_STEPS + 3):   # the controller is silent from step 1 on
        shown += trains(b.feed("/train/state", m.state(k, 0.01 * k, 0.1), k))
    assert [r["step"] for r in shown] == [1, 2]
    assert all(r["command_fresh"] == 0 and r["a_cmd_mps2"] == 0.5 for r in shown)
    assert [r["step"] for r in trains(b.finish())] == list(range(3, REORDER_STEPS + 3))


def test_a_command_that_comes_after_the_next_state_still_pairs_with_its_own():
    b = ViewBuilder()
    out = feed_all(b, [("/train/state", m.state(7, 1.0, 1.0), 7),
                       ("/train/state", m.state(8, 1.01, 1.0), 8),
                       ("/train/command", m.command(7, 0.3, 1.0, 1.0), 7),
                       ("/train/command", m.command(8, 0.4, 1.01, 1.0), 8)])
    assert [(r["step"], r["a_cmd_mps2"], r["command_fresh"]) for r in trains(out)] == [
        (7, 0.3, 1), (8, 0.4, 1)]


def test_energy_is_the_kpis_traction_energy():
    """Eq. 11-13 as metrics sums it: state j+1's force acted from s_j to s_{j+1}."""
    rng = np.random.default_rng(3)
    steps = 400
    s = np.cumsum(rng.uniform(0.0, 0.3, steps))
    force = rng.uniform(-2e5, 3e5, steps)
    b = ViewBuilder()
    records = []
    for k in range(-20, steps):   # a departure lead first: no energy before step 0
        sk, fk = (0.0, 5e4) if k < 0 else (s[k], force[k])
        b.feed("/train/state", m.state(k, sk, 1.0, fk), k)
        records += trains(b.feed("/train/command", m.command(k, 0.0, sk, 1.0), k))
    expected = traction_energy_j(s, np.append(force[1:], 0.0)) / 1e3
    assert records[19]["step"] == -1 and records[19]["energy_kJ"] == 0.0
    assert records[-1]["energy_kJ"] == pytest.approx(expected, rel=1e-12)


def test_limits_at_the_train_are_the_safety_curves_read_out():
    rng = np.random.default_rng(5)
    grid = np.sort(np.r_[0.0, rng.uniform(0, 500, 40), 500.0])
    v = rng.uniform(5, 25, len(grid))
    positions = np.r_[grid, rng.uniform(-5, 505, 200)]
    curve = SpeedCurve(grid, v)
    assert [limit_at(grid.tolist(), v.tolist(), float(x)) for x in positions] == \
        curve.at(positions).tolist()
    b = ViewBuilder()
    b.feed("/line/safety_limit", m.table("line/safety_limit", LIMITS), 0)
    b.feed("/train/state", m.state(0, 100.2, 12.0), 0)
    (record,) = trains(b.feed("/train/command", m.command(0, 0.0, 100.0, 12.0), 0))
    assert (record["safety_limit_mps"], record["ebi_mps"], record["line_limit_mps"]) == (
        13.0, 14.0, 15.0)
    assert record["margin_mps"] == pytest.approx(1.0)


def test_the_line_view_puts_plan_and_limits_on_one_grid():
    b = ViewBuilder()
    (line_only,) = b.feed("/line/safety_limit", m.table("line/safety_limit", LIMITS), 5)
    assert line_only[0] == "/view/line" and line_only[1]["plan_v_mps"] == [None] * 4
    profile = [[0.0, 0.0, 0.0, 0.5, 1], [1.0, 0.0, 0.0, 0.5, 1], [10.0, 50.0, 10.0, 0.0, 2],
               [30.0, 250.0, 10.0, -0.5, 4], [40.0, 300.0, 0.0, 0.0, 4]]
    out = b.feed("/plan/profile", m.table("plan/profile", profile), 6)
    plan = dict((topic, payload) for topic, payload, _ in out)
    assert plan["/view/plan"]["s_m"] == [0.0, 0.0, 50.0, 250.0, 300.0]
    line = plan["/view/line"]
    assert len({len(v) for v in line.values()}) == 1
    assert line["s_m"] == [0.0, 50.0, 100.0, 100.5, 250.0, 300.0]
    assert line["plan_v_mps"] == [0.0, 10.0, 10.0, 10.0, 10.0, 0.0]
    assert line["safety_mps"][line["s_m"].index(100.5)] == 13.0


def test_trips_restart_energy_and_a_new_interval_continues_the_line_position():
    b = ViewBuilder()

    def trip(first_s, last_s):
        records = []
        for k, s in ((-1, first_s), (0, first_s), (1, last_s)):
            b.feed("/train/state", m.state(k, s, 1.0, 1e5), k)
            records += trains(b.feed("/train/command", m.command(k, 0.0, s, 1.0), k))
        return records

    b.feed("/line/description", m.text("# run_id: x\ninterval: A-B\n"), 0)
    first = trip(0.0, 800.0)
    second = trip(0.0, 800.0)   # the same interval again (a service)
    b.feed("/line/description", m.text("# run_id: x\ninterval: B-C\n"), 0)
    third = trip(0.0, 500.0)
    assert [r["trip"] for r in first + second + third] == [1] * 3 + [2] * 3 + [3] * 3
    assert [r["line_position_m"] for r in second] == [0.0, 0.0, 800.0]
    assert [r["line_position_m"] for r in third] == [800.0, 800.0, 1300.0]
    assert third[-1]["ref_line_position_m"] == 1300.0
    assert first[-1]["energy_kJ"] == third[-1]["energy_kJ"] * 800 / 500 == 80000.0


def test_statuses_events_and_departures_become_log_entries():
    b = ViewBuilder("/train1")
    assert b.train_topic == "/train1/view/train" == view_topics("/train1")["train"].name
    out = feed_all(b, [
        ("/train1/plan/status", m.status({"state": "failed", "message": "no plan"}),
         3_500_000_000),
        ("/train1/train/depart", m.status({"trip": 2}), 4),
        ("/train1/train/events", m.status({"event": "watchdog-brake", "message": "no command",
                                           "step": 12, "t_s": 0.12, "s_m": 3.5}), 5),
        ("/train1/control/events", m.status({"event": "state-fresh", "message": "ok"}), 6)])
    entries = [p for topic, p, _ in out]
    assert all(topic == "/train1/view/events" for topic, _, _ in out)
    assert entries[0]["timestamp"] == {"sec": 3, "nsec": 500_000_000}
    assert [(e["name"], e["level"]) for e in entries] == [
        ("plan/status", 4), ("train/depart", 2), ("train/events", 4), ("control/events", 2)]
    assert entries[0]["message"] == "failed: no plan"
    assert entries[2]["message"] == "watchdog-brake (t_s 0.12, s_m 3.5): no command"


def test_a_message_it_cannot_read_is_reported_once_and_never_raises():
    b = ViewBuilder()
    first = b.feed("/train/status", m.text("not json"), 1)
    again = b.feed("/train/status", m.text("[1, 2]"), 2)
    assert again is None and b.errors == {"/train/status": 2}
    (entry,) = [p for _, p, _ in first]
    assert entry["level"] == 3 and "not shown in the view" in entry["message"]
    assert b.feed("/train/state", b"\x00\x01\x00\x00", 3)[0][1]["name"] == "view"
    assert b.feed("/plan/progress", m.table("plan/progress", [[1, 2, 3, 4]]), 4) is None
