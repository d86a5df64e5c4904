"""Recording ROS 2 messages to MCAP the way rosbag2 does, and reading them back, without rclpy.

`Rosbag2McapWriter` writes raw CDR messages with rosbag2's schemas and channel metadata;
`read_recording` / `summarize_recording` read finished and truncated files; `QosSpec` with
`format_offered_qos` / `parse_offered_qos` carry the publishers' QoS through a recording;
`recover_recording` rewrites a truncated file as a finished one for other tools. The
file format and what survives a crash are described in docs/RECORDING.md.
"""
from metro_ato.recording.qos import QosSpec, format_offered_qos, parse_offered_qos, replay_qos
from metro_ato.recording.reader import (
    RecordedMessage,
    RecordingReader,
    RecordingSummary,
    TopicSummary,
    TruncatedRecordingWarning,
    read_recording,
    summarize_recording,
)
from metro_ato.recording.recover import recover_recording
from metro_ato.recording.schema import TypeDefinition, type_definition
from metro_ato.recording.writer import Rosbag2McapWriter, TopicInfo

__all__ = [
    "QosSpec", "format_offered_qos", "parse_offered_qos", "replay_qos",
    "RecordedMessage", "RecordingReader", "RecordingSummary", "TopicSummary",
    "TruncatedRecordingWarning", "read_recording", "summarize_recording",
    "TypeDefinition", "type_definition", "Rosbag2McapWriter", "TopicInfo", "recover_recording",
]
