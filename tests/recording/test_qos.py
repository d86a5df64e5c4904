"""offered_qos_profiles YAML: rosbag2's format, its integer (metadata version <= 8) form, errors."""
from __future__ import annotations

import pytest
import yaml

from metro_ato.errors import MetroAtoError, ParameterError
from metro_ato.recording import QosSpec, format_offered_qos, parse_offered_qos, replay_qos

LATCHED = QosSpec("reliable", "transient_local", 1, "keep_last")

# rosbag2_storage::serialize_rclcpp_qos_vector (yaml-cpp YAML::Dump) for one KEEP_LAST(1)
# RELIABLE TRANSIENT_LOCAL publisher with default deadline/lifespan/liveliness.
ROSBAG2_TEXT = """\
- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""

# the same profile as Foxy/Humble bags (metadata version <= 8) stored it
INTEGER_TEXT = """\
- history: 1
  depth: 1
  reliability: 1
  durability: 1
  deadline: {sec: 0, nsec: 0}
  lifespan: {sec: 0, nsec: 0}
  liveliness: 1
  liveliness_lease_duration: {sec: 0, nsec: 0}
  avoid_ros_namespace_conventions: false
- history: 3
  depth: 0
  reliability: 2
  durability: 2
  deadline: {sec: 0, nsec: 0}
  lifespan: {sec: 0, nsec: 0}
  liveliness: 1
  liveliness_lease_duration: {sec: 0, nsec: 0}
  avoid_ros_namespace_conventions: false"""


def test_format_is_rosbag2s_text():
    assert format_offered_qos([LATCHED]) == ROSBAG2_TEXT
    assert format_offered_qos([]) == "[]"


def test_round_trip_of_every_policy_combination():
    profiles = [QosSpec(r, d, depth, h) for r in ("reliable", "best_effort")
                for d in ("volatile", "transient_local")
                for depth, h in ((1, "keep_last"), (50, "keep_last"), (0, "keep_all"))]
    text = format_offered_qos(profiles)
    assert parse_offered_qos(text) == tuple(profiles)
    assert len(yaml.safe_load(text)) == len(profiles)


def test_integer_enums_of_older_bags_are_read():
    assert parse_offered_qos(INTEGER_TEXT) == (
        LATCHED, QosSpec("best_effort", "volatile", 0, "unknown"))


def test_empty_metadata_means_no_known_offer():
    assert parse_offered_qos("") == () and parse_offered_qos("[]") == ()


@pytest.mark.parametrize("text, message", [
    ("- history: keep_last\n  depth: [", "not valid YAML"),
    ("history: keep_last", "expected a YAML sequence"),
    ("- 3", r"\[0\]: 3 is not allowed: expected a mapping"),
    (ROSBAG2_TEXT.replace("  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n", ""),
     "missing field.*lifespan"),
    (ROSBAG2_TEXT.replace("reliability: reliable", "reliability: sometimes"),
     "field 'reliability': 'sometimes' is not allowed"),
    (ROSBAG2_TEXT.replace("durability: transient_local", "durability: 7"),
     "field 'durability': 7 is not allowed"),
    (ROSBAG2_TEXT.replace("depth: 1", "depth: -2"), "field 'depth': -2"),
    (ROSBAG2_TEXT.replace("    nsec: 854775807\n  liveliness:", "    nsec: x\n  liveliness:"),
     "field 'lifespan'"),
])
def test_malformed_qos_yaml_is_rejected_with_the_field(text, message):
    with pytest.raises(MetroAtoError, match=message):
        parse_offered_qos(text, "run.mcap: channel /x")


@pytest.mark.parametrize("kwargs, field", [
    ({"reliability": "RELIABLE"}, "reliability"),
    ({"durability": "latched"}, "durability"),
    ({"history": "keep_some"}, "history"),
    ({"depth": -1}, "depth"),
    ({"depth": 1.5}, "depth"),
    ({"depth": 0, "history": "keep_last"}, "depth"),
])
def test_qos_spec_validation_names_the_field(kwargs, field):
    with pytest.raises(ParameterError, match=f"QosSpec.{field}"):
        QosSpec(**kwargs)


def test_replay_keeps_latched_topics_latched():
    assert replay_qos([LATCHED]) == LATCHED and replay_qos([LATCHED]).latched
    assert replay_qos([LATCHED, LATCHED]) == LATCHED


def test_replay_falls_back_to_defaults_on_mixed_or_unknown_offers():
    mixed = [LATCHED, QosSpec("best_effort", "volatile", 5)]
    assert replay_qos(mixed) == QosSpec("reliable", "volatile", 5, "keep_last")
    assert replay_qos([]) == QosSpec("reliable", "volatile", 10, "keep_last")
    unknown = QosSpec("best_effort", "volatile", 0, "unknown")
    assert replay_qos([unknown]) == QosSpec("best_effort", "volatile", 10, "keep_last")


def test_same_data_as_the_independent_rosbags_writer(tmp_path):
    """rosbags' own rosbag2 MCAP writer (version 9) serializes the same QoS to the same YAML
    data (its key order differs: it sorts keys; rosbag2 and we keep the rmw field order)."""
    from mcap.reader import make_reader
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    infinite = QosTime(9223372036, 854775807)
    profiles = {"/latched": LATCHED, "/stream": QosSpec("best_effort", "volatile", 5)}
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, spec in profiles.items():
            qos = Qos(QosHistory[spec.history.upper()], spec.depth,
                      QosReliability[spec.reliability.upper()],
                      QosDurability[spec.durability.upper()], infinite, infinite,
                      QosLiveliness.AUTOMATIC, infinite, False)
            writer.add_connection(topic, "std_msgs/msg/String",
                                  typestore=get_typestore(Stores.ROS2_JAZZY),
                                  offered_qos_profiles=[qos])
    (path,) = (tmp_path / "bag").glob("*.mcap")
    with open(path, "rb") as stream:
        channels = make_reader(stream).get_summary().channels.values()
    for channel in channels:
        theirs = channel.metadata["offered_qos_profiles"]
        ours = format_offered_qos([profiles[channel.topic]])
        assert yaml.safe_load(theirs) == yaml.safe_load(ours)
        assert parse_offered_qos(theirs) == (profiles[channel.topic],)


def test_conversion_to_and_from_rclpy_profiles():
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                           qos_profile_sensor_data)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    spec = QosSpec.from_rmw(latched.reliability, latched.durability, latched.depth,
                            latched.history)
    assert spec == LATCHED
    sensor = qos_profile_sensor_data
    assert QosSpec.from_rmw(sensor.reliability, sensor.durability, sensor.depth,
                            sensor.history) == QosSpec("best_effort", "volatile", 5)
    reliability, durability, depth, history = replay_qos([spec]).rmw_values
    rebuilt = QoSProfile(reliability=ReliabilityPolicy(reliability),
                         durability=DurabilityPolicy(durability), depth=depth,
                         history=HistoryPolicy(history))
    assert rebuilt == latched
    assert QosSpec.from_rmw(2, 2, 0, 3) == QosSpec("best_effort", "volatile", 0, "unknown")
    with pytest.raises(MetroAtoError, match="reliability = 9"):
        QosSpec.from_rmw(9, 1, 1, 1)
