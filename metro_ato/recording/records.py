"""The records of an MCAP stream in file order, parsed with struct: chunks opened, message
indexes skipped.

It yields what `mcap.stream_reader.StreamReader(validate_crcs=True)` yields (the mcap
library's record classes; chunk CRCs and the data section CRC checked), minus the
MessageIndex records nobody here reads. Message records, nearly every record of a recording,
are one unpack each instead of the mcap library's read per field; other records are parsed
by the mcap library from their bytes. A read that comes short raises `EndOfFile`.
"""
from __future__ import annotations

import struct
import zlib
from io import BytesIO
from typing import IO, Any, Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import CRCValidationError

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")          # opcode, length
_MESSAGE = struct.Struct("<HIQQ")       # channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQII")        # start, end, uncompressed size, CRC, compression length
_DATA_LENGTH = struct.Struct("<Q")
_PARSED_BY_MCAP = {Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
                   Opcode.CHANNEL: Channel, Opcode.ATTACHMENT: Attachment,
                   Opcode.ATTACHMENT_INDEX: AttachmentIndex, Opcode.CHUNK_INDEX: ChunkIndex,
                   Opcode.DATA_END: DataEnd, Opcode.METADATA: Metadata,
                   Opcode.METADATA_INDEX: MetadataIndex, Opcode.STATISTICS: Statistics,
                   Opcode.SUMMARY_OFFSET: SummaryOffset}


def _read(stream: IO[bytes], size: int) -> bytes:
    data = stream.read(size) if size else b""
    if len(data) < size:
        raise EndOfFile()
    return data


def _message(data: bytes, start: int, end: int) -> Message:
    channel_id, sequence, log_time, publish_time = _MESSAGE.unpack_from(data, start)
    return Message(channel_id=channel_id, log_time=log_time, data=data[start + 22:end],
                   publish_time=publish_time, sequence=sequence)


def _by_mcap(opcode: int, body: bytes) -> Any:
    kind = _PARSED_BY_MCAP.get(opcode)
    return None if kind is None else kind.read(ReadDataStream(BytesIO(body)))


def _chunk_data(body: bytes) -> bytes:
    """The uncompressed records of a chunk record's body, CRC checked."""
    start, end, size, crc, name_length = _CHUNK.unpack_from(body, 0)
    at = _CHUNK.size
    compression = body[at:at + name_length].decode("utf-8")
    at += name_length
    (length,) = _DATA_LENGTH.unpack_from(body, at)
    at += _DATA_LENGTH.size
    data = body[at:at + length]
    if len(data) < length:
        raise EndOfFile()
    if compression == "zstd":
        import zstandard
        data = zstandard.decompress(data, size)
    elif compression == "lz4":
        import lz4.frame
        data = lz4.frame.decompress(data)
    elif compression:
        raise McapError(f"unsupported chunk compression {compression!r}")
    if crc != 0 and zlib.crc32(data) != crc:
        raise CRCValidationError(expected=crc, actual=zlib.crc32(data), record=Chunk(
            compression=compression, data=b"", message_end_time=end,
            message_start_time=start, uncompressed_crc=crc, uncompressed_size=size))
    return data


def _chunk_records(body: bytes) -> Iterator[Any]:
    data = _chunk_data(body)
    at, size = 0, len(data)
    while at < size:
        opcode, length = _RECORD.unpack_from(data, at)
        at += _RECORD.size
        end = at + length
        if end > size:
            raise McapError(f"a chunk record of {length} bytes runs past its chunk's end")
        if opcode == Opcode.MESSAGE:
            yield _message(data, at, end)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            yield _by_mcap(opcode, data[at:end])
        at = end


def iter_records(stream: IO[bytes]) -> Iterator[Any]:
    """Every record of the MCAP `stream` from its magic to the footer's magic (see the module
    docstring)."""
    magic = _read(stream, len(MAGIC))
    if magic != MAGIC:
        raise InvalidMagic(tuple(magic))
    crc = zlib.crc32(magic)   # the data section CRC: every byte before the DataEnd record
    while True:
        head = _read(stream, _RECORD.size)
        opcode, length = _RECORD.unpack(head)
        body = _read(stream, length)
        if opcode == Opcode.CHUNK:
            yield from _chunk_records(body)
        elif opcode == Opcode.MESSAGE:
            yield _message(body, 0, len(body))
        elif opcode != Opcode.MESSAGE_INDEX:
            record = _by_mcap(opcode, body)
            if (opcode == Opcode.DATA_END and record.data_section_crc != 0
                    and record.data_section_crc != crc):
                raise CRCValidationError(expected=record.data_section_crc, actual=crc,
                                         record=record)
            if record is not None:
                yield record
            if opcode == Opcode.FOOTER:
                if _read(stream, len(MAGIC)) != MAGIC:
                    raise InvalidMagic("at the end")
                return
        crc = zlib.crc32(body, zlib.crc32(head, crc))
