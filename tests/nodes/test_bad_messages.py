"""Malformed messages into every subscription's decoder: each is rejected with a MessageError
(or DataFileError for documents) naming the field, the value and what is allowed.

The decoders are tested directly here; tests/nodes/test_nodes_survive.py shows over DDS
that the controller and the plant keep running after such messages.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from metro_ato.errors import DataFileError, MetroAtoError
from metro_ato.io import DEFAULT_LINE, DEFAULT_TRAIN
from metro_ato.io.documents import line_from_text, train_from_text
from metro_ato.nodes.contract import topic
from metro_ato.nodes.inbox import ProfileInbox, ScenarioInbox, profile_from_msg
from metro_ato.nodes.messages import (
    MessageError,
    RowCodec,
    json_from_msg,
    table_from_msg,
    table_msg,
)
from metro_ato.profile import PROFILE_FIELDS

STATE = topic("train/state").fields
GOOD_STATE = [3.0, 0.03, 0.5, 1.0, 0.2, 1e5, 0.0, 0.2, 0.5, 1.0, 0.0]
LINE_TEXT = open(DEFAULT_LINE).read()
TRAIN_TEXT = open(DEFAULT_TRAIN).read()


def state_msg(values=GOOD_STATE, rows=1):
    return table_msg("train/state", np.tile(values, (rows, 1)))


def relabel(msg, rows_label=None, columns_label=None):
    dims = list(msg.layout.dim)
    if rows_label is not None:
        dims[0] = MultiArrayDimension(label=rows_label, size=dims[0].size, stride=dims[0].stride)
    if columns_label is not None:
        dims[1] = MultiArrayDimension(label=columns_label, size=dims[1].size,
                                      stride=dims[1].stride)
    msg.layout.dim = dims
    return msg


def resized(msg, rows=None, columns=None, data=None, offset=0, dims=None):
    out = Float64MultiArray()
    d = list(msg.layout.dim) if dims is None else dims
    if rows is not None:
        d[0] = MultiArrayDimension(label=d[0].label, size=rows, stride=d[0].stride)
    if columns is not None:
        d[1] = MultiArrayDimension(label=d[1].label, size=columns, stride=d[1].stride)
    out.layout.dim = d
    out.layout.data_offset = offset
    out.data = list(msg.data) if data is None else data
    return out


def with_value(field, value, msg_fields=STATE, base=GOOD_STATE):
    values = list(base)
    values[msg_fields.index(field)] = value
    return state_msg(values)


# -- tables (table_from_msg): every Float64MultiArray topic --------------------------------------
TABLE_CASES = [
    ("wrong-column-labels", lambda: relabel(state_msg(), columns_label="a,b,c"),
     ["layout labels", "'a,b,c'", "expected ['rows@<run id>', 'step,t_s"]),
    ("wrong-rows-label", lambda: relabel(state_msg(), rows_label="lines"),
     ["layout labels", "'lines'", "expected ['rows@<run id>'"]),
    ("one-dimension", lambda: resized(state_msg(), dims=[state_msg().layout.dim[1]]),
     ["layout labels", "expected ['rows@<run id>'"]),
    ("three-dimensions", lambda: resized(state_msg(), dims=[*state_msg().layout.dim,
                                                          MultiArrayDimension(label="x")]),
     ["layout labels", "expected ['rows@<run id>'"]),
    ("no-layout", lambda: Float64MultiArray(data=GOOD_STATE), ["layout labels []"]),
    ("data-shorter-than-layout", lambda: resized(state_msg(), data=GOOD_STATE[:-1]),
     ["shape 1x11 with 10 values", "expected rows x 11 values"]),
    ("data-longer-than-layout", lambda: resized(state_msg(), data=GOOD_STATE + [1.0]),
     ["with 12 values", "expected rows x 11 values"]),
    ("columns-size-wrong", lambda: resized(state_msg(), columns=5),
     ["shape 1x5", "expected rows x 11 values"]),
    ("zero-rows", lambda: resized(state_msg(), rows=0, data=[]),
     ["shape 0x11", "not allowed"]),
    ("data-offset", lambda: resized(state_msg(), offset=3),
     ["offset 3", "offset 0"]),
    ("nan-time", lambda: with_value("t_s", math.nan),
     ["t_s = nan (row 0) is not allowed: expected a finite number"]),
    ("infinite-speed", lambda: with_value("v_mps", math.inf),
     ["v_mps = inf (row 0) is not allowed: expected a finite number"]),
    ("minus-infinite-position", lambda: with_value("s_m", -math.inf),
     ["s_m = -inf (row 0)", "expected a finite number"]),
    ("nan-in-a-later-row", lambda: table_msg("train/state", [GOOD_STATE, [math.nan] * 11]),
     ["step = nan (row 1)"]),
]


@pytest.mark.parametrize("name, make, fragments", TABLE_CASES, ids=[c[0] for c in TABLE_CASES])
def test_table_from_msg_rejects_malformed_tables(name, make, fragments):
    with pytest.raises(MessageError) as err:
        table_from_msg("train/state", make())
    message = str(err.value)
    assert message.startswith("train/state: ") and "not allowed" in message, message
    for fragment in fragments:
        assert fragment in message, message


def test_table_from_msg_accepts_the_contract_and_allowed_nan():
    rows = table_from_msg("train/state", state_msg())
    assert rows.shape == (1, 11) and rows[0, 3] == 1.0
    msg = with_value("v_measured_mps", math.nan)  # a failed sensor is reported, not dropped
    assert math.isnan(table_from_msg("train/state", msg,
                                     allow_non_finite=("v_measured_mps",))[0, 9])


# -- one-row codecs (RowCodec.decode): train/state, train/command -----------------------------
CODEC_CASES = [
    ("two-rows", lambda: state_msg(rows=2), ["2 rows are not allowed: expected one"]),
    ("nan-speed", lambda: with_value("v_mps", math.nan),
     ["v_mps = nan is not allowed: expected a finite number"]),
    ("infinite-step", lambda: with_value("step", math.inf),
     ["step = inf is not allowed: expected a finite number"]),
    ("wrong-labels", lambda: relabel(state_msg(), columns_label="step,t_s"),
     ["layout labels", "'step,t_s'"]),
    ("empty", lambda: Float64MultiArray(), ["layout labels []"]),
    ("short-data", lambda: resized(state_msg(), data=GOOD_STATE[:3]),
     ["with 3 values", "expected rows x 11"]),
]


@pytest.mark.parametrize("name, make, fragments", CODEC_CASES, ids=[c[0] for c in CODEC_CASES])
def test_row_codec_rejects_malformed_rows(name, make, fragments):
    codec = RowCodec("train/state", allow_non_finite=("s_measured_m", "v_measured_mps"))
    with pytest.raises(MessageError) as err:
        codec.decode(make())
    for fragment in fragments:
        assert fragment in str(err.value), str(err.value)


def test_row_codec_passes_a_nan_measurement_where_allowed():
    codec = RowCodec("train/state", allow_non_finite=("s_measured_m", "v_measured_mps"))
    row = codec.decode(with_value("s_measured_m", math.nan))
    assert math.isnan(row[STATE.index("s_measured_m")]) and row[3] == 1.0


# -- JSON status strings (json_from_msg): plan/status, train/status, control/status -----------
JSON_CASES = [
    ("truncated", '{"state": "ready", "mess', "invalid JSON"),
    ("garbled", "\x00\x01state=ready", "invalid JSON"),
    ("empty", "", "invalid JSON"),
    ("a-list", '["ready"]', "JSON list is not allowed: expected an object"),
    ("a-number", "42", "JSON int is not allowed: expected an object"),
    ("a-string", '"ready"', "JSON str is not allowed"),
    ("deeply-nested", "[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ("huge-integer", '{"t_s": ' + "9" * 5000 + "}", "at most 4300 digits"),
]


@pytest.mark.parametrize("name, text, fragment", JSON_CASES, ids=[c[0] for c in JSON_CASES])
def test_json_from_msg_rejects_malformed_status(name, text, fragment):
    with pytest.raises(MessageError) as err:
        json_from_msg("train/status", String(data=text))
    message = str(err.value)
    assert message.startswith("train/status: ") and fragment in message, message
    assert "not allowed" in message and "\n" not in message


# -- YAML documents (line_from_text, train_from_text): line/description, line/vehicle ---------
def _line_with(**changes):
    doc = yaml.safe_load(LINE_TEXT)
    doc.update(changes)
    return yaml.safe_dump(doc)


DOC_CASES = [
    ("line-truncated", line_from_text, LINE_TEXT[: len(LINE_TEXT) // 2], "<", "not allowed"),
    ("line-garbled-yaml", line_from_text, "name: [unclosed\n\tlength: 3", "<line", "valid YAML"),
    ("line-wrong-format", line_from_text, _line_with(format="metro_ato.line/2"), "format",
     "'metro_ato.line/1'"),
    ("line-nan-length", line_from_text, _line_with(length=".nan").replace("'.nan'", ".nan"),
     "length", "finite"),
    ("line-huge-integer-length", line_from_text, _line_with(length=10 ** 400), "length",
     "a finite number"),
    ("line-too-long", line_from_text, _line_with(length=1e12), "length",
     "at most 200000 m"),
    ("line-deeply-nested", line_from_text, "a: " + "[" * 1000, "<document>",
     "nested at most"),
    ("line-a-list", line_from_text, "- 1\n- 2\n", "<document>", "a mapping of fields"),
    ("line-empty", line_from_text, "", "<document>", "a mapping of fields"),
    ("line-python-tag", line_from_text, "!!python/object/apply:os.system ['true']", "<line",
     "valid YAML"),
    ("train-truncated", train_from_text, TRAIN_TEXT[: len(TRAIN_TEXT) // 3], "", "not allowed"),
    ("train-negative-mass", train_from_text, TRAIN_TEXT.replace("\nmass: ", "\nmass: -"), "mass",
     "> 0"),
    ("train-number-too-long", train_from_text, "mass: " + "9" * 5000, "<document>",
     "at most 4300 digits"),
]


@pytest.mark.parametrize("name, parse, text, field, allowed", DOC_CASES,
                         ids=[c[0] for c in DOC_CASES])
def test_documents_from_topics_are_rejected_with_a_clear_message(name, parse, text, field,
                                                                 allowed):
    with pytest.raises(DataFileError) as err:
        parse(text, "topic line/description")
    message = str(err.value)
    assert message.startswith("topic line/description: field '"), message
    assert field in message and allowed in message and "\n" not in message, message


def test_the_good_documents_parse():
    assert line_from_text(LINE_TEXT, "t").length_m == 2045
    assert train_from_text(TRAIN_TEXT, "t").mass_kg == 339_600


# -- reference profiles (profile_from_msg, used by ProfileInbox): plan/profile ----------------
def profile_rows(n=50):
    t = np.linspace(0.0, 100.0, n)
    v = np.minimum(10.0, 20.0 - np.abs(t - 50.0) * 0.4).clip(0.0)
    s = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (v[1:] + v[:-1]))])
    return np.column_stack([t, s, v, np.gradient(v, t), np.ones(n)])


def profile_with(column, row, value):
    rows = profile_rows()
    rows[row, PROFILE_FIELDS.index(column)] = value
    return table_msg("plan/profile", rows)


PROFILE_CASES = [
    ("nan-speed", lambda: profile_with("v_mps", 7, math.nan), "v_mps = nan (row 7)"),
    ("infinite-time", lambda: profile_with("t_s", 49, math.inf), "t_s = inf (row 49)"),
    ("time-not-increasing", lambda: profile_with("t_s", 10, 0.0), "strictly increasing times"),
    ("position-decreasing", lambda: profile_with("s_m", 20, -5.0), "non-decreasing positions"),
    ("negative-speed", lambda: profile_with("v_mps", 5, -1.0),
     "v_mps = -1 (row 5) is not allowed: expected a value in [0, 300]"),
    ("huge-speed", lambda: profile_with("v_mps", 5, 1e300), "v_mps = 1e+300 (row 5)"),
    ("huge-acceleration", lambda: profile_with("a_mps2", 3, -1e9), "a_mps2 = -1e+09"),
    ("unknown-mode", lambda: profile_with("mode", 4, 9.0), "mode = 9 (row 4) is not allowed"),
    ("fractional-mode", lambda: profile_with("mode", 4, 1.5), "mode = 1.5 (row 4)"),
    ("mode-overflowing-int8", lambda: profile_with("mode", 0, 1e10), "mode = 1e+10"),
    ("duration-too-long", lambda: table_msg("plan/profile", [[-90_000, 0, 0, 0, 1],
                                                             [90_000, 10, 0, 0, 1]]),
     "a duration of 180000 s is not allowed: expected at most 100000 s"),
    ("one-sample", lambda: table_msg("plan/profile", profile_rows()[:1]), "at least two"),
    ("state-layout-on-the-profile-topic", lambda: relabel(profile_with("t_s", 0, 0.0),
                                                          columns_label=",".join(STATE)),
     "layout labels"),
]


@pytest.mark.parametrize("name, make, fragment", PROFILE_CASES, ids=[c[0] for c in PROFILE_CASES])
def test_profile_messages_are_checked_beyond_the_layout(name, make, fragment):
    with pytest.raises(MessageError) as err:
        profile_from_msg(make())
    message = str(err.value)
    assert message.startswith("plan/profile: ") and fragment in message, message
    assert "not allowed" in message


def test_a_good_profile_message_decodes():
    profile = profile_from_msg(table_msg("plan/profile", profile_rows()))
    assert profile.running_time_s == 100.0 and len(profile.t_s) == 50


# -- the inboxes: a bad message is counted and logged, the last good value stays --------------
class FakeNode:
    """What the inboxes use of a node: subscriptions (kept, not spun) and a logger."""

    def __init__(self):
        self.callbacks, self.errors = {}, []

    def create_subscription(self, _type, name, callback, _qos, raw=False):
        self.callbacks[name] = callback
        return name

    def get_logger(self):
        return self

    def error(self, text):
        self.errors.append(text)


def test_scenario_inbox_keeps_the_last_good_pair():
    node, ready = FakeNode(), []
    inbox = ScenarioInbox(node, lambda vehicle, line: ready.append((vehicle, line)))
    node.callbacks["line/description"](String(data=LINE_TEXT))
    node.callbacks["line/vehicle"](String(data=TRAIN_TEXT))
    assert len(ready) == 1
    good_line = inbox.line
    node.callbacks["line/description"](String(data="length: [oops"))
    node.callbacks["line/vehicle"](String(data=TRAIN_TEXT.replace("\nmass: ", "\nmass: -")))
    assert inbox.rejected == 2 and len(ready) == 1 and inbox.line is good_line
    assert "invalid YAML" in node.errors[0] and "'mass'" in node.errors[1]


def test_scenario_inbox_rejects_a_pair_the_node_cannot_build_on():
    node, ready = FakeNode(), []

    def on_ready(vehicle, line):
        if vehicle.mass_kg > 400e3:
            raise MetroAtoError(f"mass {vehicle.mass_kg:g} kg is too heavy for this node")
        ready.append(vehicle)
    inbox = ScenarioInbox(node, on_ready)
    node.callbacks["line/vehicle"](String(data=TRAIN_TEXT))
    node.callbacks["line/description"](String(data=LINE_TEXT))
    node.callbacks["line/vehicle"](String(data=TRAIN_TEXT.replace("\nmass: 339.6",
                                                                  "\nmass: 500")))
    assert inbox.rejected == 1 and inbox.vehicle.mass_kg == 339_600 and len(ready) == 1
    assert "too heavy" in node.errors[0]


def test_profile_inbox_keeps_the_last_good_profile():
    node, received = FakeNode(), []
    inbox = ProfileInbox(node, received.append)
    node.callbacks["plan/profile"](table_msg("plan/profile", profile_rows()))
    good = inbox.profile
    for case in PROFILE_CASES:
        node.callbacks["plan/profile"](case[1]())
    assert inbox.rejected == len(PROFILE_CASES) and inbox.profile is good
    assert received == [good] and all("ignored a reference profile" in e for e in node.errors)


# -- run ids: no node acts on another run's message ----------------------------------------------
RUN_A, RUN_B = "0123456789abcdef", "fedcba9876543210"


def test_every_encoding_carries_the_run_id_and_rejects_another_runs():
    from metro_ato.nodes.identity import ForeignMessage, with_document_header
    from metro_ato.nodes.inbox import document_text
    from metro_ato.nodes.messages import RowCodec, json_from_msg, json_msg

    table = table_msg("train/state", [GOOD_STATE], RUN_A)
    assert table.layout.dim[0].label == f"rows@{RUN_A}"
    assert table_from_msg("train/state", table, run_id=RUN_A).shape == (1, 11)
    assert table_from_msg("train/state", table).shape == (1, 11)   # '' accepts any run
    for own in (RUN_B, ):
        with pytest.raises(ForeignMessage, match=f"run {RUN_A} is not this run's"):
            table_from_msg("train/state", table, run_id=own)
    with pytest.raises(ForeignMessage, match="no run"):
        table_from_msg("train/state", table_msg("train/state", [GOOD_STATE]), run_id=RUN_A)
    codec_a, codec_b = RowCodec("train/state", run_id=RUN_A), RowCodec("train/state", run_id=RUN_B)
    data = codec_a.encode_cdr(GOOD_STATE)
    assert list(codec_a.decode_cdr(data)) == GOOD_STATE
    with pytest.raises(ForeignMessage):
        codec_b.decode_cdr(data)
    with pytest.raises(ForeignMessage):   # a plain row (no run) on a run's topic
        codec_a.decode_cdr(RowCodec("train/state").encode_cdr(GOOD_STATE))
    status = json_msg({"state": "ready"}, RUN_A)
    assert json_from_msg("plan/status", status, RUN_A)["run_id"] == RUN_A
    with pytest.raises(ForeignMessage):
        json_from_msg("plan/status", status, RUN_B)
    document = with_document_header(LINE_TEXT, RUN_A)
    assert document_text("line/description", document, RUN_A) == document
    with pytest.raises(ForeignMessage):
        document_text("line/description", LINE_TEXT, RUN_A)


def test_inboxes_ignore_and_count_another_runs_data():
    from metro_ato.nodes.guard import InputGuard
    from metro_ato.nodes.identity import with_document_header

    node, ready, profiles = FakeNode(), [], []
    node.resolve_topic_name = lambda name: "/" + name
    node.get_publishers_info_by_topic = lambda name: []
    node.warning = node.error
    guard = InputGuard(node)
    ScenarioInbox(node, lambda vehicle, line: ready.append(line), guard, RUN_A)
    ProfileInbox(node, profiles.append, guard, RUN_A)
    node.callbacks["line/description"](String(data=with_document_header(LINE_TEXT, RUN_B)))
    node.callbacks["line/vehicle"](String(data=TRAIN_TEXT))          # no run id at all
    node.callbacks["plan/profile"](table_msg("plan/profile", profile_rows(), RUN_B))
    assert ready == [] and profiles == []
    assert guard.foreign == {("/line/description", RUN_B): 1, ("/line/vehicle", ""): 1,
                             ("/plan/profile", RUN_B): 1}
    node.callbacks["line/description"](String(data=with_document_header(LINE_TEXT, RUN_A)))
    node.callbacks["line/vehicle"](String(data=with_document_header(TRAIN_TEXT, RUN_A)))
    node.callbacks["plan/profile"](table_msg("plan/profile", profile_rows(), RUN_A))
    assert len(ready) == 1 and len(profiles) == 1
