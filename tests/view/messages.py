"""The contract's messages serialized as the graph sends them (rclpy.serialization and the nodes'
own codecs work without rclpy.init: no DDS participant), for the view's tests."""
from __future__ import annotations

from rclpy.serialization import serialize_message

from metro_ato.nodes.messages import RowCodec, clock_cdr, json_msg, table_msg

RUN_ID = "0123456789abcdef"
STATE = RowCodec("train/state", run_id=RUN_ID)
COMMAND = RowCodec("train/command", run_id=RUN_ID)


def state(step: int, s_m: float, v_mps: float, traction_n: float = 0.0, t_s: float | None = None,
          emergency: float = 0.0) -> bytes:
    """train/state of `step` (fields: step, t_s, s_m, v_mps, a_mps2, traction_n, braking_n,
    actuator_mps2, s_measured_m, v_measured_mps, emergency)."""
    t = step * 0.01 if t_s is None else t_s
    return STATE.encode_cdr([step, t, s_m, v_mps, 0.1, traction_n, 0.0, 0.05, s_m, v_mps,
                             emergency])


def command(step: int, a_cmd: float, s_ref: float, v_ref: float, status: float = 0.0) -> bytes:
    return COMMAND.encode_cdr([step, step * 0.01, a_cmd, s_ref, v_ref, status])


def table(topic: str, rows) -> bytes:
    return serialize_message(table_msg(topic, rows, RUN_ID))


def status(payload: dict) -> bytes:
    return serialize_message(json_msg(payload, RUN_ID))


def text(data: str) -> bytes:
    from std_msgs.msg import String
    return serialize_message(String(data=data))


def clock(time_ns: int) -> bytes:
    return clock_cdr(time_ns)
