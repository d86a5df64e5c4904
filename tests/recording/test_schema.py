"""ros2msg schema texts and type hashes, as rosbag2 builds them from the installed .msg files."""
from __future__ import annotations

import hashlib
import json

import pytest

from metro_ato.errors import MetroAtoError
from metro_ato.recording.schema import (
    DELIMITER,
    find_msg_file,
    msg_dependencies,
    type_definition,
)

from .samples import TOPICS

# What Fast DDS discovery reported for a std_msgs/msg/String publisher on this machine
# (rclpy Node.get_publishers_info_by_topic(...).topic_type_hash, rclpy 9.1.2, kilted wheels).
STRING_HASH_FROM_DISCOVERY = ("RIHS01_df668c740482bbd48fb39d76a70dfd4b"
                              "d59db1288021743503259e948f6b1a18")


def _parts(schema_text: str) -> list[tuple[str, str]]:
    """[(type name, its text)], the root first with name ''."""
    chunks = schema_text.split(f"\n{DELIMITER}\n")
    parts = [("", chunks[0])]
    for chunk in chunks[1:]:
        first, _, text = chunk.partition("\n")
        assert first.startswith("MSG: "), first
        parts.append((first[len("MSG: "):], text))
    return parts


def test_float64_multiarray_schema_is_the_msg_files_with_nested_types():
    definition = type_definition("std_msgs/msg/Float64MultiArray")
    parts = _parts(definition.schema_text)
    assert [name for name, _ in parts] == ["", "std_msgs/MultiArrayLayout",
                                           "std_msgs/MultiArrayDimension"]
    for name, text in parts:
        path = find_msg_file(name or "std_msgs/msg/Float64MultiArray")
        assert text == path.read_text(), name
    assert definition.schema_encoding == "ros2msg"
    assert definition.type_name == "std_msgs/msg/Float64MultiArray"
    assert definition.msg_path.parent.parts[-2:] == ("std_msgs", "msg")


def test_nested_types_across_packages_are_visited_depth_first_in_sorted_order():
    parts = _parts(type_definition("action_msgs/msg/GoalStatusArray").schema_text)
    assert [name for name, _ in parts] == ["", "action_msgs/GoalStatus", "action_msgs/GoalInfo",
                                           "builtin_interfaces/Time",
                                           "unique_identifier_msgs/UUID"]


def test_each_nested_type_appears_once():
    parts = _parts(type_definition("rosgraph_msgs/msg/Clock").schema_text)
    assert [name for name, _ in parts] == ["", "builtin_interfaces/Time"]
    header = _parts(type_definition("std_msgs/Header").schema_text)
    assert [name for name, _ in header] == ["", "builtin_interfaces/Time"]


def test_dependency_parser_skips_primitives_constants_comments_and_bounds():
    text = ("# Header header  (a comment)\nint8 STATUS_OK=1\nstring<=8 name\nwstring w\n"
            "  Point[] points  # local type\nbuiltin_interfaces/Time[<=3] stamps\n"
            "uint8[16] uuid\nPoint origin\n")
    assert msg_dependencies(text, "geometry") == ["builtin_interfaces/Time", "geometry/Point"]


def _rihs01(json_path) -> str:
    """REP 2011 type hash recomputed from the type description (default values left out)."""
    description = json.loads(json_path.read_text())["type_description_msg"]

    def strip(td):
        return {"type_name": td["type_name"],
                "fields": [{"name": f["name"], "type": f["type"]} for f in td["fields"]]}

    hashed = {"type_description": strip(description["type_description"]),
              "referenced_type_descriptions": sorted(
                  (strip(t) for t in description["referenced_type_descriptions"]),
                  key=lambda t: t["type_name"])}
    text = json.dumps(hashed, separators=(", ", ": "), ensure_ascii=False)
    return "RIHS01_" + hashlib.sha256(text.encode()).hexdigest()


@pytest.mark.parametrize("type_name", sorted({spec[0] for spec in TOPICS.values()}))
def test_type_hash_is_the_root_types_hash(type_name):
    definition = type_definition(type_name)
    assert definition.type_hash == _rihs01(definition.msg_path.with_suffix(".json"))


def test_type_hash_matches_what_dds_discovery_reports():
    assert type_definition("std_msgs/msg/String").type_hash == STRING_HASH_FROM_DISCOVERY
    layout = type_definition("std_msgs/msg/MultiArrayLayout").type_hash
    assert type_definition("std_msgs/msg/Float64MultiArray").type_hash != layout


@pytest.mark.parametrize("type_name, message", [
    ("std_msgs/msg/Strng", r"unknown message type 'std_msgs/msg/Strng'.*did you mean "
                           r"'std_msgs/msg/String'"),
    ("train_msgs/msg/State", r"unknown message package 'train_msgs'"),
    ("String", r"expected 'package/msg/Type'"),
    ("std_msgs/msg/", r"expected 'package/msg/Type'"),
    ("std_msgs/srv/Trigger", r"only message types"),
    (42, r"expected 'package/msg/Type'"),
])
def test_unknown_or_malformed_types_give_clear_errors(type_name, message):
    with pytest.raises(MetroAtoError, match=message):
        type_definition(type_name)


def test_missing_hash_file_is_reported(tmp_path, monkeypatch):
    share = tmp_path / "share" / "fake_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "Speed.msg").write_text("float64 v_mps\n")
    monkeypatch.setattr("sys.prefix", str(tmp_path))
    with pytest.raises(MetroAtoError, match=r"Speed\.json: missing"):
        type_definition("fake_msgs/msg/Speed")
    (share / "Speed.json").write_text('{"type_hashes": [{"type_name": "fake_msgs/msg/Speed", '
                                      '"hash_string": "RIHS01_' + "ab" * 32 + '"}]}')
    type_definition.cache_clear()
    assert type_definition("fake_msgs/msg/Speed").type_hash == "RIHS01_" + "ab" * 32
    type_definition.cache_clear()
