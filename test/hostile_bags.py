"""MCAP files built record by record, for the hostile cases of the bag tests: decompression
bombs (one small chunk that expands to hundreds of MB of tiny records), chunks whose
header lies about their size, huge declared lengths, channels of the wrong type, several
channels on one topic. The records are those of the MCAP spec, written here by hand so
that a test can make any of them lie."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Iterator
from pathlib import Path

MAGIC = b'\x89MCAP0\r\n'
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
ATTACHMENT, DATA_END = 0x09, 0x0F


def record(opcode: int, body: bytes) -> bytes:
    return bytes([opcode]) + struct.pack('<Q', len(body)) + body


def string(text: str) -> bytes:
    data = text.encode('utf-8')
    return struct.pack('<I', len(data)) + data


def header() -> bytes:
    return record(HEADER, string('ros2') + string('hostile test'))


def schema(sid: int, name: str, text: str = '') -> bytes:
    data = text.encode('utf-8')
    body = struct.pack('<H', sid) + string(name) + string('ros2msg')
    return record(SCHEMA, body + struct.pack('<I', len(data)) + data)


def channel(cid: int, sid: int, topic: str) -> bytes:
    body = struct.pack('<HH', cid, sid) + string(topic) + string('cdr')
    return record(CHANNEL, body + struct.pack('<I', 0))


def message(cid: int, log_time_ns: int, data: bytes = b'') -> bytes:
    return record(MESSAGE, struct.pack('<HIQQ', cid, 0, log_time_ns, log_time_ns) + data)


def attachment(data_length: int, data: bytes = b'') -> bytes:
    """An attachment whose data field declares ``data_length`` bytes (the record holds
    ``data``)."""
    body = struct.pack('<QQ', 0, 0) + string('bomb.bin') + string('application/octet-stream')
    body += struct.pack('<Q', data_length) + data + struct.pack('<I', 0)
    return record(ATTACHMENT, body)


def _compressor(compression: str):
    if compression == 'zstd':
        import zstandard

        stream = zstandard.ZstdCompressor().compressobj()
        return stream.compress, stream.flush
    if compression == 'lz4':
        import lz4.frame

        stream = lz4.frame.LZ4FrameCompressor()
        head = stream.begin()
        first = [head]

        def compress(data: bytes) -> bytes:
            out = first.pop() if first else b''
            return out + stream.compress(data)

        return compress, stream.flush
    return (lambda data: data), (lambda: b'')


def chunk(
    pieces: Iterable[bytes],
    compression: str = 'zstd',
    declared: int | None = None,
    with_crc: bool = True,
) -> bytes:
    """A chunk of the records in ``pieces`` (streamed: a bomb's records are never all in
    memory here); ``declared``: the uncompressed size its header claims (default: true)."""
    compress, flush = _compressor(compression)
    size, crc, parts = 0, 0, []
    for piece in pieces:
        size += len(piece)
        crc = zlib.crc32(piece, crc)
        parts.append(compress(piece))
    parts.append(flush())
    data = b''.join(parts)
    declared = size if declared is None else declared
    body = struct.pack('<QQQI', 0, 0, declared, crc if with_crc else 0)
    body += string(compression) + struct.pack('<Q', len(data)) + data
    return record(CHUNK, body)


def repeated(record_bytes: bytes, total: int, block: int = 1 << 20) -> Iterator[bytes]:
    """``record_bytes`` again and again, about ``total`` bytes in all, in blocks."""
    per_block = max(1, block // len(record_bytes))
    piece = record_bytes * per_block
    count = max(1, total // len(record_bytes))
    while count > 0:
        n = min(count, per_block)
        yield piece if n == per_block else record_bytes * n
        count -= n


def mcap(*records: bytes) -> bytes:
    """A whole file: magic, header, ``records``, DataEnd (no CRC), a footer without a
    summary, magic."""
    end = record(DATA_END, struct.pack('<I', 0))
    footer = record(FOOTER, struct.pack('<QQI', 0, 0, 0))
    return MAGIC + header() + b''.join(records) + end + footer + MAGIC


def bomb(
    path: Path,
    total: int = 250 * 2**20,
    compression: str = 'zstd',
    topic: str = '/quad/odom',
    type_name: str = 'nav_msgs/msg/Odometry',
    data: bytes = b'',
) -> Path:
    """One small chunk that expands to ``total`` bytes of tiny message records (each
    ``data`` on ``topic``); its header tells the truth."""
    records = repeated(message(1, 1, data), total)
    path.write_bytes(mcap(schema(1, type_name), channel(1, 1, topic), chunk(records, compression)))
    return path


def write_messages(path: Path, messages: Iterable[tuple[str, str, int, bytes, int]]) -> Path:
    """A bag of ``messages`` (topic, type name, log time ns, CDR data, source): one channel
    per (topic, type, source), so one topic can have several channels, as two recorders'
    bags merged or a writer of another kind would have it."""
    from mcap.writer import CompressionType, Writer

    with open(path, 'wb') as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='hostile test')
        schemas: dict[str, int] = {}
        channels: dict[tuple[str, str, int], int] = {}
        for topic, type_name, log_time, data, source in messages:
            if type_name not in schemas:
                schemas[type_name] = writer.register_schema(type_name, 'ros2msg', b'')
            key = (topic, type_name, source)
            if key not in channels:
                channels[key] = writer.register_channel(topic, 'cdr', schemas[type_name])
            writer.add_message(channels[key], log_time, data, log_time)
        writer.finish()
    return path
