"""Sample messages of every type the project records, serialized the way a raw subscription sees
them (rclpy.serialization works without rclpy.init), and value comparison helpers."""
from __future__ import annotations

import dataclasses
from typing import Any

from action_msgs.msg import GoalInfo, GoalStatus, GoalStatusArray
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Float64MultiArray, Header, MultiArrayDimension, String

from metro_ato.recording import QosSpec

STATE_LABELS = "t_s,s_m,v_mps,a_mps2,traction_n,braking_n,mode,step"


def state(step: int) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=STATE_LABELS, size=8, stride=8)]
    msg.layout.data_offset = 0
    t = step * 0.01
    msg.data = [t, 12.5 * t, 20.0 - 0.1 * (step % 7), -0.35, 1.5e5, 0.0, 2.0, float(step)]
    return msg


def grid(step: int) -> Float64MultiArray:
    """A 2 x 3 array with two labelled dimensions and a data offset."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="row", size=2, stride=6),
                      MultiArrayDimension(label="column", size=3, stride=3)]
    msg.layout.data_offset = 1
    msg.data = [float("nan")] + [step + 0.5 * k for k in range(6)]
    return msg


def text(step: int) -> String:
    return String(data=f"status {step}: ok, Zhuomashan → Heluobu")


def flag(step: int) -> Bool:
    return Bool(data=step % 3 == 0)


def clock(step: int) -> Clock:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(step * 10_000_000, 1_000_000_000)
    return msg


def header(step: int) -> Header:
    msg = Header(frame_id=f"train{step % 2}")
    msg.stamp.sec, msg.stamp.nanosec = 1_700_000_000 + step, 123_456_789
    return msg


def goal_status(step: int) -> GoalStatusArray:
    """Nested types from three packages, a fixed-size uint8[16] array and int8 constants."""
    info = GoalInfo()
    info.goal_id.uuid = [(step + k) % 256 for k in range(16)]
    info.stamp.sec = step
    return GoalStatusArray(status_list=[GoalStatus(goal_info=info,
                                                   status=GoalStatus.STATUS_EXECUTING)])


# topic -> (type name, builder, offered QoS)
TOPICS = {
    "/train/state": ("std_msgs/msg/Float64MultiArray", state, QosSpec("reliable", "volatile", 1)),
    "/train/grid": ("std_msgs/msg/Float64MultiArray", grid, QosSpec("best_effort", "volatile", 5)),
    "/line/profile_status": ("std_msgs/msg/String", text,
                             QosSpec("reliable", "transient_local", 1)),
    "/plant/stopped": ("std_msgs/msg/Bool", flag, QosSpec("reliable", "volatile", 10)),
    "/clock": ("rosgraph_msgs/msg/Clock", clock, QosSpec("best_effort", "volatile", 1)),
    "/train/header": ("std_msgs/msg/Header", header, QosSpec("reliable", "volatile", 10,
                                                              "keep_all")),
    "/planner/goals": ("action_msgs/msg/GoalStatusArray", goal_status,
                       QosSpec("reliable", "transient_local", 1)),
}


def serialized(topic: str, step: int) -> tuple[Any, bytes]:
    msg = TOPICS[topic][1](step)
    return msg, serialize_message(msg)


def as_plain(value: Any) -> Any:
    """A decoded message from any reader (rclpy, mcap_ros2, rosbags) as plain Python values."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if hasattr(value, "tolist"):                      # numpy arrays (rosbags), array.array
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [as_plain(v) for v in value]
    if hasattr(value, "get_fields_and_field_types"):  # rclpy message
        names = list(value.get_fields_and_field_types())
    elif dataclasses.is_dataclass(value):              # rosbags message (constants are ClassVars)
        names = [f.name for f in dataclasses.fields(value) if not f.name.startswith("__")]
    else:                                             # mcap_ros2 dynamic message
        names = [n for n in value.__slots__ if not n.startswith("_")]
    # ROS constants are UPPER_CASE, fields lower case; rosbags lists constants as fields
    return {name: as_plain(getattr(value, name)) for name in names if not name.isupper()}


def same_values(a: Any, b: Any) -> bool:
    """Equal plain values, NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_values(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_values(x, y) for x, y in zip(a, b))
    return a == b
