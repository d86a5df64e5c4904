"""A recorder stand-in run as a subprocess: writes the control-loop stream (state, command and
clock per 10 ms step) at a paced rate until it is killed, printing `written durable` after every
message. On SIGTERM it closes the recording from the signal handler and exits 0.

    python writer_child.py OUT.mcap RATE_MSG_PER_S [CHUNK_SIZE_BYTES]
"""
from __future__ import annotations

import signal
import sys
import time

from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from metro_ato.errors import MetroAtoError
from metro_ato.recording import QosSpec, Rosbag2McapWriter


def control_loop_messages(step: int) -> list[tuple[str, bytes]]:
    state = Float64MultiArray()
    state.layout.dim = [MultiArrayDimension(label="t_s,s_m,v_mps,a_mps2,traction_n,braking_n,"
                                            "mode,step", size=8, stride=8)]
    t = step * 0.01
    state.data = [t, 10.0 * t, 10.0, 0.1, 1.2e5, 0.0, 1.0, float(step)]
    command = Float64MultiArray()
    command.layout.dim = [MultiArrayDimension(label="step,t_s,force_n,mode", size=4, stride=4)]
    command.data = [float(step), t, 1.1e5, 1.0]
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = divmod(step * 10_000_000, 1_000_000_000)
    return [("/clock", serialize_message(clock)), ("/train/state", serialize_message(state)),
            ("/train/command", serialize_message(command))]


TOPICS = {"/clock": ("rosgraph_msgs/msg/Clock", QosSpec("best_effort", "volatile", 1)),
          "/train/state": ("std_msgs/msg/Float64MultiArray", QosSpec(depth=1)),
          "/train/command": ("std_msgs/msg/Float64MultiArray", QosSpec(depth=1))}


def main(path: str, rate: float, chunk_size: int | None) -> int:
    options = {} if chunk_size is None else {"chunk_size_bytes": chunk_size}
    writer = Rosbag2McapWriter(path, overwrite=True, **options)
    stop = []

    def on_sigterm(signum, frame):
        writer.close()       # deferred when it interrupts a write
        stop.append(signum)

    signal.signal(signal.SIGTERM, on_sigterm)
    for topic, (type_name, qos) in TOPICS.items():
        writer.add_topic(topic, type_name, qos)
    period = 1.0 / rate
    next_time = time.perf_counter()
    step = 0
    try:
        while not stop:
            for topic, data in control_loop_messages(step):
                next_time += period
                delay = next_time - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                time_ns = step * 10_000_000
                writer.write(topic, data, time_ns, time_ns)
                print(writer.message_count, writer.durable_message_count, flush=True)
            step += 1
    except MetroAtoError:
        if not stop:
            raise
    finally:
        writer.close()
    print("closed", writer.message_count, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], float(sys.argv[2]),
                  int(sys.argv[3]) if len(sys.argv) > 3 else None))
