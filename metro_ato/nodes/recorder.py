"""Recorder node: every contract topic as raw CDR into a rosbag2-compatible MCAP file.

Subscribes first (raw, with the contract's QoS, deep queues so nothing is dropped), then the
launcher waits until every publisher is matched before the train departs. Log time is the
receive time on the node's clock (sim time under `use_sim_time`); publish time is the receive
time too, because message-info callbacks crash under EventsExecutor (ROS2_NOTES.md).
`close()` finishes the file; it runs on shutdown, Ctrl-C and SIGTERM.
"""
from __future__ import annotations

import struct
import sys
from dataclasses import replace

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from metro_ato.errors import MetroAtoError
from metro_ato.nodes.contract import load_contract
from metro_ato.nodes.qos import message_class, qos_profile
from metro_ato.nodes.runtime import run_node
from metro_ato.recording import Rosbag2McapWriter

NAME = "recorder"
RECORD_DEPTH = 1000  # 10000 made every delivery 30 % slower here; 1000 costs nothing
_CLOCK = struct.Struct("<iI")


class Recorder(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        self.declare_parameter("output", "", ParameterDescriptor(
            description="MCAP file to write (must not exist)", read_only=True))
        self.declare_parameter("chunk_size_bytes", 48 * 1024, ParameterDescriptor(
            description="MCAP chunk size: at most one chunk is lost on SIGKILL", read_only=True))
        output = self.get_parameter("output").value
        if not output:
            raise MetroAtoError("recorder: parameter 'output' = '' is not allowed: expected the "
                                "path of the MCAP file to write")
        self.writer = Rosbag2McapWriter(output,
                                        chunk_size_bytes=self.get_parameter(
                                            "chunk_size_bytes").value)
        self.received: dict[str, int] = {}
        self._latest_clock_ns = [-1]
        self._raw_subs = []
        for spec in load_contract().values():
            name = self.resolve_topic_name(spec.name)
            self.writer.add_topic(name, spec.type_name, spec.qos)
            self.received[name] = 0
            if spec.qos.durability == "transient_local":
                qos = qos_profile(spec.qos)
            else:  # never drop on this side: a writer's KEEP_LAST does not bind its readers
                qos = qos_profile(replace(spec.qos, history="keep_all",
                                          depth=max(RECORD_DEPTH, spec.qos.depth)))
            self._raw_subs.append(self.create_subscription(
                message_class(spec.type_name), name, self._callback(name), qos, raw=True))

    @property
    def topics(self) -> list[str]:
        return list(self.received)

    def _callback(self, name: str):
        writer, clock, received = self.writer, self.get_clock(), self.received
        sim_time = self.get_parameter("use_sim_time").value
        latest = self._latest_clock_ns
        if name == "/clock" and sim_time:
            def on_clock(data: bytes) -> None:
                # The receive time on sim time is the clock just received: parse the CDR
                # (4-byte header, int32 sec, uint32 nanosec) instead of asking the time source.
                sec, nsec = _CLOCK.unpack_from(data, 4)
                latest[0] = sec * 1_000_000_000 + nsec
                writer.write(name, data, latest[0], latest[0])
                received[name] += 1
            return on_clock
        if sim_time:
            def on_message_sim(data: bytes) -> None:
                now = latest[0] if latest[0] >= 0 else clock.now().nanoseconds
                writer.write(name, data, now, now)
                received[name] += 1
            return on_message_sim

        def on_message(data: bytes) -> None:
            now = clock.now().nanoseconds
            writer.write(name, data, now, now)
            received[name] += 1
        return on_message

    def close(self) -> None:
        self.writer.close()


def main(args: list[str] | None = None) -> int:
    return run_node(Recorder, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
