"""Rewrite a truncated recording as a finished one, so every MCAP tool opens it.

rosbags (`AnyReader`: "File end magic is invalid"), `mcap`'s seeking reader and rosbag2 need
the footer a killed recorder never wrote. `recover_recording` copies every readable message
with its original schema text, channel metadata, times and sequence numbers into a new file
written by `Rosbag2McapWriter`, which then has a summary, statistics and footer.
"""
from __future__ import annotations

import os
from pathlib import Path

from mcap.records import Channel, Message, Schema

from metro_ato.errors import MetroAtoError
from metro_ato.recording.reader import RecordingReader, RecordingSummary
from metro_ato.recording.schema import SCHEMA_ENCODING, TypeDefinition
from metro_ato.recording.writer import MESSAGE_ENCODING, Rosbag2McapWriter


def recover_recording(path: str | os.PathLike, out_path: str | os.PathLike, *,
                      overwrite: bool = False, **writer_options) -> RecordingSummary:
    """Copy the readable part of `path` into a finished recording at `out_path`; returns the
    summary of the source (its `truncated` flag and warnings say what was recovered)."""
    source, target = Path(path), Path(out_path)
    if source.resolve() == target.resolve():
        raise MetroAtoError(f"{target}: recovering a recording into itself is not allowed: "
                            "give another output path")
    reader = RecordingReader(source)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with Rosbag2McapWriter(target, overwrite=overwrite, **writer_options) as writer:
        for record in reader.records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                schema = schemas.get(record.schema_id)
                if (schema is None or schema.encoding != SCHEMA_ENCODING
                        or record.message_encoding != MESSAGE_ENCODING):
                    raise MetroAtoError(
                        f"{source}: channel {record.topic}: only cdr messages with ros2msg "
                        f"schemas can be recovered (found {record.message_encoding!r}, "
                        f"{schema.encoding if schema else 'no schema'!r})")
                definition = TypeDefinition(schema.name, schema.data.decode("utf-8"),
                                            record.metadata.get("topic_type_hash", ""),
                                            None, ())
                writer.add_topic(record.topic, schema.name,
                                 record.metadata.get("offered_qos_profiles", ""), definition)
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise MetroAtoError(f"{source}: message on unknown channel id "
                                        f"{record.channel_id} (no channel record before it)")
                writer.write(channel.topic, record.data, record.log_time, record.publish_time,
                             record.sequence)
    return reader.summary()
