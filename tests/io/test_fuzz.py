"""Fuzzing the loaders and the message decoders with hypothesis: whatever the input, only a
MetroAtoError may escape (a RuntimeWarning from metro_ato code is an error too, pytest.ini),
and nothing hangs (each example runs under a 5 s alarm).

Light on purpose: derandomized (the same examples every run), modest example counts.
"""
from __future__ import annotations

import contextlib
import copy
import json
import math
import signal
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from metro_ato.errors import MetroAtoError
from metro_ato.io import DEFAULT_LINE, DEFAULT_TRAIN, load_line, load_train
from metro_ato.io.documents import line_from_text, train_from_text
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.nodes.contract import topic
from metro_ato.nodes.inbox import profile_from_msg
from metro_ato.nodes.messages import RowCodec, json_from_msg, table_from_msg
from tests.conftest import TTOBENCH

FUZZ = settings(derandomize=True, deadline=None, database=None, max_examples=100,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

SOURCES = {
    "line.yaml": (Path(DEFAULT_LINE).read_text(), load_line),
    "train.yaml": (Path(DEFAULT_TRAIN).read_text(), load_train),
    "track.json": ((TTOBENCH / "tracks" / "CH_Stadelhofen_Altstetten.json").read_text(),
                   load_line),
    "train.json": ((TTOBENCH / "trains" / "CH_Stadler_FLIRT_TPF.json").read_text(), load_train),
}
# Tokens that break parsers and checks: non-finite and huge numbers, structure, YAML features.
POISON = [".nan", ".inf", "-.inf", "NaN", "Infinity", "-1e309", "1e308", "9" * 400,
          "9" * 5000, "-0", "0", "-1", "[", "]", "{", "}", ":", ",", "- ", "\t", "\n", "null",
          "true", "'", '"', "&a ", "*a", "!!binary ", "!!python/object ", "? ", "#", "%YAML 1.1",
          "---", "...", "\x00", "\ufeff", "[[[[[[[[", "1e-320", "0x10", "1_000", "\u2028"]


@contextlib.contextmanager
def no_hang(seconds: float = 5.0):
    def fail(_signum, _frame):
        raise TimeoutError(f"no answer within {seconds} s: a hang")
    previous = signal.signal(signal.SIGALRM, fail)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def only_metro_ato_errors(call):
    """Run `call`; a MetroAtoError is an accepted outcome (returns None), anything else fails."""
    with no_hang():
        try:
            return call()
        except MetroAtoError as exc:
            assert str(exc), "an error without a message"
            return None


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


@st.composite
def text_mutations(draw, text: str):
    """`text` with a few spans deleted, duplicated or replaced by poison or random text."""
    out = text
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(out)))
        j = min(len(out), i + draw(st.integers(0, 40)))
        op = draw(st.sampled_from(["delete", "poison", "random", "duplicate", "truncate"]))
        if op == "delete":
            out = out[:i] + out[j:]
        elif op == "poison":
            out = out[:i] + draw(st.sampled_from(POISON)) + out[j:]
        elif op == "random":
            out = out[:i] + draw(st.text(max_size=12)) + out[j:]
        elif op == "duplicate":
            out = out[:j] + out[i:j] + out[j:]
        else:
            out = out[:i]
    return out


LEAVES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 30, 10 ** 30),
    st.sampled_from([0, -1, 1e300, -1e300, 1e-300, 10 ** 400, True, False, None, "", "inf",
                     "infinity", "-inf", "nan", "km/h", "m", "kN", "%", [], {}, [[]], [0],
                     [0, 1, 2], {"unit": "m", "value": 1}]),
    st.text(max_size=8),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4))


def _paths(doc, prefix=()):
    """Every path into a parsed document (mapping keys and list indices)."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


@st.composite
def document_mutations(draw, doc):
    """`doc` with a few values replaced by odd leaves, entries deleted or unknown keys added."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        op = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if op == "replace":
            parent[path[-1]] = draw(LEAVES)
        elif op == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = draw(LEAVES)
        else:
            parent.append(draw(LEAVES))
    return doc


def _dump(doc, suffix):
    if suffix == ".json":
        return json.dumps(doc)
    return yaml.safe_dump(doc, sort_keys=False)


@pytest.mark.parametrize("name", SOURCES)
def test_fuzzed_file_text_loads_or_raises_metro_ato_error(name, folder):
    text, loader = SOURCES[name]
    suffix = Path(name).suffix

    @FUZZ
    @given(text_mutations(text))
    def check(mutated):
        path = folder / f"fuzz{suffix}"
        path.write_text(mutated, encoding="utf-8", errors="surrogatepass")
        result = only_metro_ato_errors(lambda: loader(str(path)))
        assert result is None or isinstance(result, (Line, Vehicle))
    check()


@pytest.mark.parametrize("name", SOURCES)
def test_fuzzed_file_values_load_or_raise_metro_ato_error(name, folder):
    text, loader = SOURCES[name]
    suffix = Path(name).suffix
    base = json.loads(text) if suffix == ".json" else yaml.safe_load(text)

    @FUZZ
    @given(document_mutations(base))
    def check(doc):
        path = folder / f"fuzz{suffix}"
        try:
            path.write_text(_dump(doc, suffix), encoding="utf-8")
        except ValueError:  # 10**400 has no JSON/YAML text form beyond 4300 digits: skip
            return
        result = only_metro_ato_errors(lambda: loader(str(path)))
        if isinstance(result, Line):
            assert result.length_m > 0 and all(math.isfinite(v) and v > 0
                                               for v in result.speed_limits_mps.values)
        elif isinstance(result, Vehicle):
            assert result.mass_kg > 0 and math.isfinite(result.max_speed_mps)
    check()


@pytest.mark.parametrize("parse, name", [(line_from_text, "line.yaml"),
                                         (train_from_text, "train.yaml")])
def test_fuzzed_documents_on_topics_parse_or_raise_metro_ato_error(parse, name):
    @FUZZ
    @given(text_mutations(SOURCES[name][0]))
    def check(mutated):
        only_metro_ato_errors(lambda: parse(mutated, "topic"))
    check()


# -- message decoders -------------------------------------------------------------------------
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, 1.0, -1.0, 1e300, -1e300, 5e-324]))


@st.composite
def tables(draw, topic_name: str):
    """Float64MultiArray messages near the contract's layout of `topic_name`."""
    label = ",".join(topic(topic_name).fields)
    k = len(topic(topic_name).fields)
    n_dims = draw(st.sampled_from([2, 2, 2, 0, 1, 3]))
    dims = []
    for d in range(n_dims):
        text = draw(st.sampled_from(["rows", label, label[:-2], "", "x"] if d < 2 else ["x"]))
        size = draw(st.one_of(st.sampled_from([1, k, 2, 0]), st.integers(0, 2 ** 32 - 1)))
        dims.append(MultiArrayDimension(label=text, size=size, stride=size))
    msg = Float64MultiArray()
    msg.layout.dim = dims
    msg.layout.data_offset = draw(st.sampled_from([0, 0, 0, 1, 2 ** 32 - 1]))
    rows = draw(st.integers(0, 4))
    length = draw(st.sampled_from([rows * k, k, k - 1, 0, k + 1]))
    msg.data = draw(st.lists(FLOATS, min_size=length, max_size=length))
    return msg


@pytest.mark.parametrize("topic_name", ["train/state", "train/command", "line/safety_limit",
                                        "plan/profile", "plan/progress"])
def test_fuzzed_tables_decode_or_raise_message_error(topic_name):
    k = len(topic(topic_name).fields)

    @FUZZ
    @given(tables(topic_name))
    def check(msg):
        rows = only_metro_ato_errors(lambda: table_from_msg(topic_name, msg))
        if rows is not None:
            assert rows.ndim == 2 and rows.shape[1] == k and np.all(np.isfinite(rows))
    check()


@pytest.mark.parametrize("topic_name, allow", [
    ("train/state", ("s_measured_m", "v_measured_mps")), ("train/command", ())])
def test_fuzzed_rows_decode_or_raise_message_error(topic_name, allow):
    codec = RowCodec(topic_name, allow_non_finite=allow)
    fields = topic(topic_name).fields

    @FUZZ
    @given(tables(topic_name))
    def check(msg):
        row = only_metro_ato_errors(lambda: codec.decode(msg))
        if row is not None:
            assert len(row) == len(fields)
            assert all(math.isfinite(x) for f, x in zip(fields, row) if f not in allow)
    check()


@FUZZ
@given(tables("plan/profile"))
def test_fuzzed_profiles_decode_or_raise_message_error(msg):
    profile = only_metro_ato_errors(lambda: profile_from_msg(msg))
    if profile is not None:
        assert profile.running_time_s > 0 and np.all(profile.v_mps >= 0)


@st.composite
def profile_tables(draw):
    """Well-laid-out plan/profile tables with odd values (the layout fuzz above rarely gets
    past the layout check)."""
    n = draw(st.integers(1, 12))
    values = draw(st.lists(st.lists(FLOATS, min_size=5, max_size=5), min_size=n, max_size=n))
    from metro_ato.nodes.messages import table_msg
    return table_msg("plan/profile", values)


@FUZZ
@given(profile_tables())
def test_fuzzed_profile_values_decode_or_raise_message_error(msg):
    profile = only_metro_ato_errors(lambda: profile_from_msg(msg))
    if profile is not None:
        assert np.all(np.diff(profile.t_s) > 0) and np.all(np.isfinite(profile.a_mps2))


STATUS = json.dumps({"state": "arrived", "message": "stopped at 2045.000 m", "t_s": 151.2,
                     "s_m": 2045.0})


@FUZZ
@given(st.one_of(text_mutations(STATUS), st.text(max_size=60)))
def test_fuzzed_status_json_decodes_or_raises_message_error(text):
    value = only_metro_ato_errors(lambda: json_from_msg("train/status", String(data=text)))
    assert value is None or isinstance(value, dict)
