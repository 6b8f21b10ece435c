"""Read an MCAP bag front to back and verify it, also one whose recorder was killed or
whose file was damaged.

Every check the file carries is made: each chunk's CRC (over its uncompressed records),
the data section's CRC (in DataEnd) and the summary's CRC (in the Footer), where the
writer stored them (a CRC of 0 means none). A chunk that fails its check, or a record
that cannot be parsed, is skipped and described in :attr:`Bag.damage` (which chunk, at
which offset, the topics and messages it held); reading goes on at the next chunk that
verifies, so the rest of the bag is read. Every length field is checked against the
file before anything is sliced or decompressed, so a damaged length costs no memory.

Memory is bounded whatever the file says: only a regular file is opened (a FIFO or a
device is refused by its type), and it is mapped, not copied; a chunk is decompressed
PIECE_BYTES at a time and never past its declared size (at most MAX_CHUNK_BYTES); what
the read keeps is at most MAX_KEPT_RECORDS records and MAX_KEPT_BYTES, past which it
stops and says so (:attr:`Bag.over_limit`).

The summary at the end of an MCAP file is only an index: every schema, channel and
message is also in the data section. A file cut off by SIGKILL therefore reads up to its
last complete chunk (:attr:`Bag.truncated`). :attr:`Bag.complete` is True only for a file
read to its footer with every check passed and no message missing against the summary's
counts; otherwise :attr:`Bag.problem` says why in one line and :attr:`Bag.lost` counts
the messages lost per topic (None where the file does not tell).
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Statistics

from apf_bag.bag_writer import METADATA_KEY, METADATA_NAME, BagError, parse_qos_profiles
from apf_common.safe_yaml import YamlError, load_yaml
from apf_common.untrusted import file_kind

MCAP_MAGIC = b'\x89MCAP0\r\n'
# What one chunk may expand to: no chunk this project writes comes near it (512 KiB by
# default); a damaged size field must not make the reader try to decompress gigabytes.
MAX_CHUNK_BYTES = 256 * 2**20
# What one read keeps in memory in all: the messages (their data and the objects holding
# them, MESSAGE_COST each), schemas and channels, and how many of them. A mission's bag
# keeps a few MB; a 16-vehicle fleet's, whose worlds are 7.7 kB a vehicle a period, about
# 6 MB and 6000 messages a second of sim time. A decompression bomb (a 24 kB chunk of 250
# MB of tiny messages) is cut here instead of growing to gigabytes.
MAX_KEPT_BYTES = 2**30
MAX_KEPT_RECORDS = 2_000_000
MESSAGE_COST = 200  # bytes a kept message costs beside its data (measured: 150-220)
PIECE_BYTES = 2**20  # a chunk is decompressed this much at a time
COMPRESSIONS = ('', 'zstd', 'lz4')

# MCAP record opcodes (https://mcap.dev/spec).
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
MESSAGE_INDEX, CHUNK_INDEX, ATTACHMENT, ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
STATISTICS, METADATA, METADATA_INDEX, SUMMARY_OFFSET, DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
RECORD_HEADER = 9  # opcode (1) and length (8)
MESSAGE_FIELDS = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
FOOTER_RECORD = RECORD_HEADER + 20
DATA_END_RECORD = RECORD_HEADER + 4
# Opcodes 0x80 and up are for private records, which readers skip; 0x00 and 0x10-0x7F are
# never written, so meeting one means the reader is not at a record boundary.
PRIVATE_OPCODES = 0x80
RECORD_NAMES = {
    HEADER: 'header',
    FOOTER: 'footer',
    SCHEMA: 'schema',
    CHANNEL: 'channel',
    MESSAGE: 'message',
    CHUNK: 'chunk',
    MESSAGE_INDEX: 'message index',
    CHUNK_INDEX: 'chunk index',
    ATTACHMENT: 'attachment',
    ATTACHMENT_INDEX: 'attachment index',
    STATISTICS: 'statistics',
    METADATA: 'metadata',
    METADATA_INDEX: 'metadata index',
    SUMMARY_OFFSET: 'summary offset',
    DATA_END: 'DataEnd',
}


@dataclass
class BagChannel:
    """One topic of a bag: its type, definition, QoS and hash as recorded."""

    id: int
    topic: str
    type_name: str
    schema_encoding: str
    definition: str
    message_encoding: str
    qos_profiles: list[dict[str, Any]]
    type_hash: str
    metadata: dict[str, str]


@dataclass(slots=True)
class BagMessage:
    """One message as recorded (slots: a bag keeps hundreds of thousands)."""

    topic: str
    log_time: int  # ns, receive time on the recorder's clock
    publish_time: int  # ns
    data: bytes  # CDR
    channel: BagChannel | None  # None only while the bag is being read


@dataclass
class BagDamage:
    """One damaged part of a bag: where it is, what is wrong, what it cost.

    ``lost``: messages per topic that the part held (from the message indexes written
    after a chunk), None when the file does not tell.
    """

    offset: int
    what: str  # 'chunk', 'record', 'data section', 'summary', 'messages'
    detail: str
    chunk: int | None = None  # the chunk's index in the file (0 = first), when known
    lost: dict[str, int] | None = None

    def describe(self) -> str:
        if self.what == 'chunk':
            where = f'chunk {self.chunk} at offset {self.offset}'
        elif self.what == 'record':
            where = f'records from offset {self.offset}'
        else:
            where = self.what
        text = f'{where}: {self.detail}'
        if self.lost:
            text += f'; it held {_count_text(self.lost)}'
        return text


def _damaged(reason: str, cut: bool) -> str:
    return f'{reason} runs past the end of the file (a damaged length)' if cut else reason


def _count_text(counts: dict[str, int]) -> str:
    total = sum(counts.values())
    parts = ', '.join(f'{topic} {n}' for topic, n in sorted(counts.items()))
    return f'{total} message{"s" if total != 1 else ""} ({parts})'


@dataclass
class Bag:
    """Everything a bag holds that verified, in file order, and what did not."""

    path: Path
    profile: str = ''
    library: str = ''
    channels: dict[str, BagChannel] = field(default_factory=dict)
    messages: list[BagMessage] = field(default_factory=list)
    metadata: dict[str, Any] | None = None  # rosbag2's serialized_metadata, if written
    statistics: Statistics | None = None  # the summary's, when the summary verified
    complete: bool = False  # read to the footer, every check passed, nothing missing
    truncated: bool = False  # the file ends early (a recorder killed or out of disk)
    # Why reading stopped before the end (one line): the bag holds more than the reader
    # keeps in memory (MAX_KEPT_BYTES); what was read before verified.
    over_limit: str | None = None
    damage: list[BagDamage] = field(default_factory=list)
    # Messages lost per topic: the summary's (or the metadata record's) counts minus
    # those read; from the damaged chunks' message indexes without counts; None when
    # the file does not tell (a cut file loses an unknown tail).
    lost: dict[str, int] | None = None
    expected_counts: dict[str, int] | None = None  # per topic, and where they came from:
    counts_source: str | None = None
    problem: str | None = None  # one line: why the bag is not complete

    @property
    def damaged(self) -> bool:
        return bool(self.damage)

    @property
    def messages_lost(self) -> int | None:
        return None if self.lost is None else sum(self.lost.values())

    def counts(self) -> dict[str, int]:
        """Topic -> number of messages (topics without messages count 0)."""
        counts = dict.fromkeys(self.channels, 0)
        for message in self.messages:
            counts[message.topic] += 1
        return counts

    def on(self, topic: str) -> list[BagMessage]:
        return [m for m in self.messages if m.topic == topic]

    def find_topic(self, name: str) -> str | None:
        """The recorded topic for a relative name: ``/name`` or the one ``/ns/name``."""
        absolute = '/' + name.lstrip('/')
        if absolute in self.channels:
            return absolute
        matches = sorted(t for t in self.channels if t.endswith(absolute))
        return matches[0] if len(matches) == 1 else None


class _MalformedError(Exception):
    """A record's fields do not fit in it, or are not what the format allows."""


class _Fields:
    """Bounded reads of little-endian fields from ``view[pos:end]``."""

    def __init__(self, view: memoryview, pos: int, end: int) -> None:
        self.view, self.pos, self.end = view, pos, end

    def _unpack(self, fmt: str, size: int) -> int:
        if self.pos + size > self.end:
            raise _MalformedError('a field runs past the end of its record')
        (value,) = struct.unpack_from(fmt, self.view, self.pos)
        self.pos += size
        return value

    def u16(self) -> int:
        return self._unpack('<H', 2)

    def u32(self) -> int:
        return self._unpack('<I', 4)

    def u64(self) -> int:
        return self._unpack('<Q', 8)

    def take(self, size: int) -> memoryview:
        if size > self.end - self.pos:
            raise _MalformedError(f'a field of {size} bytes runs past the end of its record')
        piece = self.view[self.pos : self.pos + size]
        self.pos += size
        return piece

    def done(self) -> None:
        """The record must end here: a length that claims more than its fields would
        swallow the records after it."""
        if self.pos != self.end:
            raise _MalformedError(f'{self.end - self.pos} bytes after its last field')

    def prefixed(self) -> memoryview:
        return self.take(self.u32())

    def string(self) -> str:
        try:
            return str(self.prefixed(), 'utf-8')
        except UnicodeDecodeError:
            raise _MalformedError('a string is not UTF-8') from None

    def string_map(self) -> dict[str, str]:
        size = self.u32()
        inner = _Fields(self.view, self.pos, self.pos + size)
        if inner.end > self.end:
            raise _MalformedError('a map runs past the end of its record')
        out = {}
        while inner.pos < inner.end:
            key = inner.string()
            out[key] = inner.string()
        self.pos = inner.end
        return out


@dataclass
class _Chunk:
    start_time: int
    end_time: int
    uncompressed_size: int
    crc: int
    compression: str
    records: memoryview


def _chunk_fields(view: memoryview, body: int, end: int) -> _Chunk:
    f = _Fields(view, body, end)
    chunk = _Chunk(f.u64(), f.u64(), f.u64(), f.u32(), f.string(), memoryview(b''))
    size = f.u64()
    chunk.records = f.take(size)
    f.done()
    return chunk


def _pieces(chunk: _Chunk) -> Iterator[bytes]:
    """The chunk's records, uncompressed, PIECE_BYTES at a time; never more than its declared
    size plus one byte (the declared size alone is not trusted: a chunk that expands to
    more is found out after one byte more, not after gigabytes)."""
    size = chunk.uncompressed_size
    if chunk.compression not in COMPRESSIONS:
        raise _MalformedError(f'unknown compression {chunk.compression!r}')
    if size > MAX_CHUNK_BYTES:
        raise _MalformedError(
            f'declares {size} bytes uncompressed, over the limit {MAX_CHUNK_BYTES}'
        )
    if not chunk.compression:
        for at in range(0, len(chunk.records), PIECE_BYTES):
            yield bytes(chunk.records[at : at + PIECE_BYTES])
        return
    left = size + 1
    try:
        if chunk.compression == 'zstd':
            import zstandard

            # A stream reader, not decompress(): a frame header can declare any size,
            # which decompress() would allocate.
            reader = zstandard.ZstdDecompressor().stream_reader(chunk.records)
            pieces = iter(lambda: reader.read(min(PIECE_BYTES, left)), b'')
        else:
            pieces = _lz4_pieces(chunk.records, lambda: left)
        for piece in pieces:
            left -= len(piece)
            yield piece
            if left <= 0:
                return
    except _MalformedError:
        raise
    except Exception as err:  # zstd/lz4 errors on damaged data have no common base
        raise _MalformedError(f'its {chunk.compression} data do not decompress ({err})') from None


def _lz4_pieces(data: memoryview, left) -> Iterator[bytes]:
    """An LZ4 frame decompressed at most PIECE_BYTES (and ``left()``) at a time."""
    import lz4.frame

    decompressor = lz4.frame.LZ4FrameDecompressor()
    source = bytes(data)
    while not decompressor.eof and left() > 0:
        piece = decompressor.decompress(source, max_length=min(PIECE_BYTES, left()))
        source = b''
        if not piece:
            return  # the frame ends early: the size check says so
        yield piece


class _OverLimitError(Exception):
    """The bag holds more than the reader keeps in memory (MAX_KEPT_BYTES)."""


def _parse_inner(opcode: int, f: _Fields) -> tuple:
    """A schema, channel or message record as (opcode, id, value); may raise _MalformedError."""
    if opcode == SCHEMA:
        sid, name, encoding, data = f.u16(), f.string(), f.string(), f.prefixed()
        f.done()
        return SCHEMA, sid, (name, encoding, bytes(data))
    if opcode == CHANNEL:
        cid, sid, topic, encoding, metadata = (
            f.u16(),
            f.u16(),
            f.string(),
            f.string(),
            f.string_map(),
        )
        f.done()
        return CHANNEL, cid, (topic, encoding, sid, metadata)
    cid, _sequence, log_time, publish_time = f.u16(), f.u32(), f.u64(), f.u64()
    return MESSAGE, cid, (cid, log_time, publish_time, bytes(f.take(f.end - f.pos)))


def _cost(kind: int, value: tuple) -> int:
    """What keeping a parsed record costs in memory (bytes, about)."""
    if kind == MESSAGE:
        return len(value[3]) + MESSAGE_COST
    if kind == SCHEMA:
        return len(value[2]) + MESSAGE_COST
    return MESSAGE_COST + sum(len(k) + len(v) for k, v in value[3].items())


class _ChunkRecords:
    """The records of one chunk, parsed as its pieces come (a record split between
    pieces waits for the rest), kept up to MAX_KEPT_BYTES and MAX_KEPT_RECORDS in all
    (``kept``, ``records``: what the read keeps already)."""

    def __init__(self, size: int, kept: int, records: int) -> None:
        self.size = size  # the chunk's declared uncompressed size
        self.kept, self.records = kept, records  # bytes and records the read keeps
        self.parsed: list[tuple] = []
        self.pending = bytearray()
        self.offset = 0  # of pending's start in the chunk
        self.malformed: str | None = None
        self.over_limit = False

    def feed(self, piece: bytes) -> None:
        if self.malformed is not None or self.over_limit:
            return
        self.pending += piece
        try:
            used = self._parse()
        except _MalformedError as err:
            self.malformed = str(err)
            return
        except _OverLimitError:
            self.over_limit = True
            return
        del self.pending[:used]
        self.offset += used

    def _parse(self) -> int:
        """Parse the whole records in ``pending``; how many bytes they took."""
        with memoryview(self.pending) as view:
            inner, size = 0, len(view)
            while inner + RECORD_HEADER <= size:
                opcode = view[inner]
                (length,) = struct.unpack_from('<Q', view, inner + 1)
                stop = inner + RECORD_HEADER + length
                if self.offset + stop > self.size:
                    raise _MalformedError('a record runs past the end of the chunk')
                if opcode not in (SCHEMA, CHANNEL, MESSAGE):
                    # (Skipping them would let a bomb of empty records cost minutes.)
                    name = RECORD_NAMES.get(opcode, f'opcode {opcode:#04x}')
                    raise _MalformedError(
                        f'a {name} record inside it (a chunk holds schemas, channels and messages)'
                    )
                if self.kept + length > MAX_KEPT_BYTES or self.records >= MAX_KEPT_RECORDS:
                    raise _OverLimitError
                if stop > size:
                    break
                if opcode == MESSAGE:  # the bulk of every chunk: parsed in one go
                    if length < MESSAGE_FIELDS.size:
                        raise _MalformedError('a message record is shorter than its fields')
                    cid, _, log_time, publish_time = MESSAGE_FIELDS.unpack_from(
                        view, inner + RECORD_HEADER
                    )
                    data = bytes(view[inner + RECORD_HEADER + MESSAGE_FIELDS.size : stop])
                    if self.kept + len(data) + MESSAGE_COST > MAX_KEPT_BYTES:
                        raise _OverLimitError
                    self.kept += len(data) + MESSAGE_COST
                    self.records += 1
                    self.parsed.append((MESSAGE, cid, (cid, log_time, publish_time, data)))
                else:
                    kind, key, value = _parse_inner(
                        opcode, _Fields(view, inner + RECORD_HEADER, stop)
                    )
                    cost = _cost(kind, value)
                    if self.kept + cost > MAX_KEPT_BYTES:
                        raise _OverLimitError
                    self.kept += cost
                    self.records += 1
                    self.parsed.append((kind, key, value))
                inner = stop
            return inner

    def problem(self) -> str | None:
        """Why the records do not fit the chunk, None when they do (or the reading
        stopped at the limit)."""
        if self.malformed is None and self.pending and not self.over_limit:
            return 'a record runs past the end of the chunk'
        return self.malformed


class _Reader:
    """One pass over the file: the data section, then the summary, then the counts."""

    def __init__(self, path: Path, data: bytes | mmap.mmap) -> None:
        self.path = path
        self.data = data
        self.view = memoryview(data)
        self.size = len(data)
        self.bag = Bag(path=path)
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, tuple[str, str, int, dict[str, str]]] = {}
        self.raw: list[tuple[int, int, int, bytes]] = []  # channel id, log, publish, data
        self.kept = 0  # bytes kept in memory (about: _cost)
        self.records = 0  # schemas, channels and messages kept
        self.seen_header = False
        self.chunks = 0
        self.data_end: int | None = None  # offset of the DataEnd record
        self.data_verified: bool | None = None  # its CRC matched; None: none stored
        self.footer_ok = False
        self.chunk_offsets: list[int] = []  # from a verified summary
        self.index_lost: dict[int, dict[int, int]] = {}  # damaged chunk offset -> cid -> n
        self.ends_early: str | None = None

    # -- the data section -----------------------------------------------------------------

    def read(self) -> Bag:
        self._footer_from_the_end()
        pos = len(MCAP_MAGIC)
        damaged_chunk: BagDamage | None = None
        while True:
            if pos == self.size:
                self.ends_early = (
                    f'the file ends at offset {pos}, after its last complete record, without '
                    'the end of its data section: it is cut short'
                )
                self.bag.truncated = True
                break
            if pos + RECORD_HEADER > self.size:
                pos = self._broken(pos, 'a record header', cut=True)
                if pos is None:
                    break
                continue
            opcode = self.view[pos]
            (length,) = struct.unpack_from('<Q', self.view, pos + 1)
            body, end = pos + RECORD_HEADER, pos + RECORD_HEADER + length
            if end > self.size:
                name = RECORD_NAMES.get(opcode, f'opcode {opcode:#04x}')
                pos = self._broken(pos, f'a {name} record of {length} bytes', cut=True)
                if pos is None:
                    break
                continue
            if not 0 < opcode <= DATA_END and opcode < PRIVATE_OPCODES:
                pos = self._broken(pos, f'opcode {opcode:#04x} is not an MCAP record')
                if pos is None:
                    break
                continue
            if opcode != MESSAGE_INDEX:
                damaged_chunk = None
            try:
                if opcode == DATA_END:
                    self._data_end(pos, body, end)
                    self._summary(end)
                    break
                if opcode == FOOTER:  # a writer without DataEnd
                    self._footer_record(pos, body, end)
                    break
                if opcode == CHUNK:
                    damaged_chunk = self._chunk(pos, body, end)
                elif opcode == MESSAGE_INDEX:
                    self._message_index(body, end, damaged_chunk)
                else:
                    self._record(opcode, body, end)
            except _OverLimitError:
                self._stop_over_limit(pos)
                break
            except _MalformedError as err:
                name = RECORD_NAMES.get(opcode, f'opcode {opcode:#04x}')
                pos = self._broken(pos, f'the {name} record is malformed: {err}')
                if pos is None:
                    break
                continue
            pos = end
        return self._finish()

    def _footer_from_the_end(self) -> None:
        """Whether the file ends with a well-formed footer and the closing magic: then a
        record running past the end is a damaged length, not a file cut short."""
        at = self.size - len(MCAP_MAGIC) - FOOTER_RECORD
        self.footer_ok = (
            at >= len(MCAP_MAGIC)
            and self.data[-len(MCAP_MAGIC) :] == MCAP_MAGIC
            and self.view[at] == FOOTER
            and struct.unpack_from('<Q', self.view, at + 1)[0] == 20
        )

    def _broken(self, pos: int, reason: str, cut: bool = False) -> int | None:
        """The record at ``pos`` cannot be read (``cut``: ``reason`` names the record that
        runs past the end of the file): go on at the next record that is a whole chunk
        (its CRC is checked then), else at the DataEnd record, else at the summary the
        footer points to; None when reading stops (the file is cut there, or damaged to
        its end)."""
        resume = self._next_chunk(pos + 1)
        if resume is None:
            resume = self.data.find(
                bytes([DATA_END]) + struct.pack('<Q', 4), pos + 1, self.size - FOOTER_RECORD
            )
            resume = None if resume < 0 else resume
        if resume is None and self.footer_ok:
            # The footer still says where the summary starts: check that much.
            footer = self.size - len(MCAP_MAGIC) - FOOTER_RECORD
            (start,) = struct.unpack_from('<Q', self.view, footer + RECORD_HEADER)
            if pos < start < self.size - FOOTER_RECORD:
                self._damage(pos, 'record', f'{_damaged(reason, cut)}; skipped to the summary')
                self._summary(start)
                return None
        if resume is None:
            if cut and not self.footer_ok:
                self.ends_early = (
                    f'the file is cut short at offset {self.size}, inside {reason} that '
                    f'starts at offset {pos}'
                )
                self.bag.truncated = True
            else:
                self._damage(pos, 'record', f'{_damaged(reason, cut)}; nothing readable after it')
            return None
        self._damage(pos, 'record', f'{_damaged(reason, cut)}; skipped to offset {resume}')
        return resume

    def _next_chunk(self, start: int) -> int | None:
        """The offset of the next record from ``start`` on that is a whole chunk: its
        fields fit its length exactly (a damaged chunk found this way is still reported)."""
        pattern = bytes([CHUNK])
        pos = self.data.find(pattern, start)
        while pos >= 0 and pos + RECORD_HEADER <= self.size:
            (length,) = struct.unpack_from('<Q', self.view, pos + 1)
            end = pos + RECORD_HEADER + length
            if end <= self.size:
                try:
                    chunk = _chunk_fields(self.view, pos + RECORD_HEADER, end)
                except _MalformedError:
                    chunk = None
                if chunk is not None and chunk.compression in COMPRESSIONS:
                    return pos
            pos = self.data.find(pattern, pos + 1)
        return None

    def _damage(self, offset: int, what: str, detail: str, **extra: Any) -> BagDamage:
        entry = BagDamage(offset, what, detail, **extra)
        self.bag.damage.append(entry)
        return entry

    def _record(self, opcode: int, body: int, end: int) -> None:
        """A record outside the chunks (verified only by the data section's CRC)."""
        f = _Fields(self.view, body, end)
        if opcode == HEADER:
            profile, library = f.string(), f.string()
            f.done()
            self.bag.profile, self.bag.library = profile, library
            self.seen_header = True
        elif opcode in (SCHEMA, CHANNEL, MESSAGE):
            self._inner(opcode, f)
        elif opcode == METADATA:
            name, values = f.string(), f.string_map()
            f.done()
            if name == METADATA_NAME and METADATA_KEY in values:
                self.bag.metadata = _load_yaml(values[METADATA_KEY])
        elif opcode == ATTACHMENT:
            self._attachment(f, body)
        # summary records in the data section and private records: skipped

    def _attachment(self, f: _Fields, body: int) -> None:
        """An attachment is not kept; its fields must fit its record, and its CRC (of
        everything before it) match, where it has one."""
        f.u64(), f.u64(), f.string(), f.string()
        f.take(f.u64())
        covered = f.pos - body
        crc = f.u32()
        f.done()
        if crc and zlib.crc32(self.view[body : body + covered]) != crc:
            self._damage(body - RECORD_HEADER, 'record', 'an attachment: CRC mismatch')

    def _inner(self, opcode: int, f: _Fields) -> None:
        kind, key, value = _parse_inner(opcode, f)
        self._keep(_cost(kind, value))
        self._commit([(kind, key, value)])

    def _keep(self, cost: int) -> None:
        """Count one record of ``cost`` bytes more kept in memory; _OverLimitError past
        MAX_KEPT_BYTES or MAX_KEPT_RECORDS."""
        if self.kept + cost > MAX_KEPT_BYTES or self.records >= MAX_KEPT_RECORDS:
            raise _OverLimitError
        self.kept += cost
        self.records += 1

    def _stop_over_limit(self, pos: int) -> None:
        self.bag.over_limit = (
            f'the bag holds more than the reader keeps in memory ({MAX_KEPT_RECORDS} '
            f'messages or {MAX_KEPT_BYTES // 2**20} MiB): {len(self.raw)} messages read, up '
            f'to the record at offset {pos}; the rest of the file is not read'
        )

    def _commit(self, records: list[tuple]) -> None:
        for kind, key, value in records:
            if kind == SCHEMA:
                self.schemas.setdefault(key, value)
            elif kind == CHANNEL:
                self.channels.setdefault(key, value)
            else:
                self.raw.append(value)

    def _chunk(self, pos: int, body: int, end: int) -> BagDamage | None:
        """Verify and read one chunk, decompressed a piece at a time; a damaged one is
        reported (returned, so that the message indexes after it can tell what it held)
        and skipped. When the records kept reach MAX_KEPT_BYTES, the rest of the chunk
        is only checked (its size and CRC), those before it are kept if it verifies, and
        _OverLimitError stops the reading."""
        index = self._chunk_index(pos)
        self.chunks += 1
        chunk = _chunk_fields(self.view, body, end)  # malformed: the caller resyncs
        parser = _ChunkRecords(chunk.uncompressed_size, self.kept, self.records)
        crc, size = 0, 0
        try:
            for piece in _pieces(chunk):
                crc, size = zlib.crc32(piece, crc), size + len(piece)
                if size > chunk.uncompressed_size:
                    break
                parser.feed(piece)
        except _MalformedError as err:
            return self._damaged_chunk(pos, index, str(err))
        declared = chunk.uncompressed_size
        if size > declared:
            detail = f'it decompresses to more than the {declared} bytes it declares'
            return self._damaged_chunk(pos, index, detail)
        if size < declared:
            detail = f'it decompresses to {size} bytes, not the {declared} it declares'
            return self._damaged_chunk(pos, index, detail)
        if chunk.crc and crc != chunk.crc:
            return self._damaged_chunk(pos, index, 'CRC mismatch (its data are damaged)')
        problem = parser.problem()
        if problem is not None:
            # Its CRC verified, so this is a writer's bug; half a chunk would be silently
            # short, so none of it is taken.
            return self._damaged_chunk(pos, index, f'its records are malformed ({problem})')
        self.kept, self.records = parser.kept, parser.records
        self._commit(parser.parsed)
        if parser.over_limit:
            raise _OverLimitError
        return None

    def _damaged_chunk(self, pos: int, index: int, detail: str) -> BagDamage:
        self.index_lost[pos] = {}
        return self._damage(pos, 'chunk', detail, chunk=index)

    def _chunk_index(self, pos: int) -> int:
        if pos in self.chunk_offsets:
            return self.chunk_offsets.index(pos)
        return self.chunks

    def _message_index(self, body: int, end: int, damaged: BagDamage | None) -> None:
        """A chunk's message index: for a damaged chunk, what it held."""
        f = _Fields(self.view, body, end)
        cid, size = f.u16(), f.u32()
        if size % 16 or f.pos + size != end:
            raise _MalformedError('a message index does not fit its record')
        if damaged is not None:
            counts = self.index_lost[damaged.offset]
            counts[cid] = counts.get(cid, 0) + size // 16

    def _data_end(self, pos: int, body: int, end: int) -> None:
        if end - body != 4:
            raise _MalformedError('the DataEnd record is not 4 bytes long')
        self.data_end = pos
        (crc,) = struct.unpack_from('<I', self.view, body)
        if crc:
            self.data_verified = zlib.crc32(self.view[:pos]) == crc
        # After a damaged chunk the mismatch only repeats what its own check found.
        if self.data_verified is False and not self.bag.damage:
            self._damage(
                pos,
                'data section',
                'CRC mismatch, though every chunk verified: a record outside the chunks '
                '(header, schema, channel, message index, metadata) is damaged',
            )

    # -- the summary ----------------------------------------------------------------------

    def _summary(self, start: int) -> None:
        """The summary section after DataEnd, up to the footer: used only if it verifies
        (its schemas and channels stand in for those of damaged chunks, its statistics
        give the counts the bag should have)."""
        at = self.size - len(MCAP_MAGIC) - FOOTER_RECORD
        if not self.footer_ok:
            footer_there = (
                at >= start
                and self.view[at] == FOOTER
                and struct.unpack_from('<Q', self.view, at + 1)[0] == 20
            )
            if footer_there:
                end = self.size - len(MCAP_MAGIC)
                self._damage(end, 'summary', 'the closing magic is damaged')
            elif self._runs_past_the_end(start):
                self.ends_early = (
                    'the file ends inside its summary, after the whole data section (the '
                    'index is missing, the messages are all there)'
                )
                self.bag.truncated = True
            else:
                self._damage(start, 'summary', 'the footer or the closing magic is damaged')
            return
        f = _Fields(self.view, at + RECORD_HEADER, at + FOOTER_RECORD)
        summary_start, offsets_start, crc = f.u64(), f.u64(), f.u32()
        if summary_start not in (0, start) or (offsets_start and not start <= offsets_start < at):
            self._damage(at, 'summary', 'the footer points outside the summary: damaged')
            return
        if crc and zlib.crc32(self.view[start : at + FOOTER_RECORD - 4]) != crc:
            self._damage(start, 'summary', 'CRC mismatch: the summary (index) is damaged')
            return
        if summary_start == 0:
            if at != start:
                self._damage(start, 'summary', 'records between DataEnd and the footer')
            return
        self._summary_records(start, at)

    def _runs_past_the_end(self, pos: int) -> bool:
        """Whether the records from ``pos`` on run into the end of the file (a file cut
        there) rather than into something that is not a record."""
        while pos < self.size:
            if pos + RECORD_HEADER > self.size:
                return True
            (length,) = struct.unpack_from('<Q', self.view, pos + 1)
            if not 0 < self.view[pos] <= DATA_END:
                return False
            pos += RECORD_HEADER + length
            if pos > self.size:
                return True
        return pos == self.size and self.data[-len(MCAP_MAGIC) :] != MCAP_MAGIC

    def _footer_record(self, pos: int, body: int, end: int) -> None:
        if end + len(MCAP_MAGIC) != self.size or self.data[end:] != MCAP_MAGIC:
            self._damage(pos, 'summary', 'the footer is not at the end of the file')

    def _summary_records(self, start: int, stop: int) -> None:
        schemas: dict[int, tuple[str, str, bytes]] = {}
        channels: dict[int, tuple[str, str, int, dict[str, str]]] = {}
        offsets: list[int] = []
        statistics = None
        pos = start
        try:
            while pos < stop:
                if pos + RECORD_HEADER > stop:
                    raise _MalformedError('a record header runs past the footer')
                opcode = self.view[pos]
                (length,) = struct.unpack_from('<Q', self.view, pos + 1)
                end = pos + RECORD_HEADER + length
                if end > stop:
                    raise _MalformedError('a record runs past the footer')
                f = _Fields(self.view, pos + RECORD_HEADER, end)
                if opcode in (SCHEMA, CHANNEL):
                    kind, key, value = _parse_inner(opcode, f)
                    (schemas if kind == SCHEMA else channels)[key] = value
                elif opcode == CHUNK_INDEX:
                    f.u64(), f.u64()
                    offsets.append(f.u64())
                elif opcode == STATISTICS:
                    statistics = _statistics(f)
                pos = end
        except _MalformedError as err:
            # The CRC matched (or there was none) and yet it does not parse: distrust it.
            self._damage(pos, 'summary', f'unreadable ({err})')
            return
        for sid, schema in schemas.items():
            self.schemas.setdefault(sid, schema)
        for cid, channel in channels.items():
            self.channels.setdefault(cid, channel)
        self.chunk_offsets = sorted(offsets)
        self.bag.statistics = statistics
        # Chunk numbers are those of the index now: renumber what was found damaged.
        for entry in self.bag.damage:
            if entry.what == 'chunk' and entry.offset in self.chunk_offsets:
                entry.chunk = self.chunk_offsets.index(entry.offset)

    # -- putting it together --------------------------------------------------------------

    def _finish(self) -> Bag:
        bag = self.bag
        if not self.seen_header and not self.raw and self.bag.over_limit is None:
            reason = self.ends_early or '; '.join(d.describe() for d in bag.damage)
            raise BagError(f'{self.path}: not a readable MCAP file ({reason or "no header"})')
        if not self.seen_header and not any(d.offset == len(MCAP_MAGIC) for d in bag.damage):
            self._damage(len(MCAP_MAGIC), 'record', 'the header record is unreadable')
        by_id: dict[int, BagChannel] = {}
        for cid, (topic, encoding, sid, metadata) in self.channels.items():
            by_id[cid] = _channel(cid, topic, encoding, metadata, self.schemas.get(sid))
            bag.channels.setdefault(topic, by_id[cid])
        orphans: dict[int, int] = {}
        self.raw.reverse()  # popped from the end: each raw record freed as its message is made
        while self.raw:
            cid, log_time, publish_time, data = self.raw.pop()
            channel = by_id.get(cid)
            if channel is None:
                orphans[cid] = orphans.get(cid, 0) + 1
                continue
            bag.messages.append(BagMessage(channel.topic, log_time, publish_time, data, channel))
        if orphans:
            ids = ', '.join(str(c) for c in sorted(orphans))
            self._damage(
                0,
                'messages',
                f'{sum(orphans.values())} messages on channel(s) {ids}, whose channel record '
                'was in a damaged part: skipped',
                lost={f'(channel {c})': n for c, n in orphans.items()},
            )
        for entry in bag.damage:
            if entry.what == 'chunk' and entry.offset in self.index_lost:
                counts = self.index_lost[entry.offset]
                entry.lost = {self._topic(c): n for c, n in counts.items()} or None
        self._counts()
        bag.complete = (
            self.seen_header
            and self.data_end is not None
            and self.footer_ok
            and not bag.damage
            and not bag.truncated
            and self.ends_early is None
            and bag.over_limit is None
        )
        if not bag.complete:
            bag.problem = self._problem()
        return bag

    def _topic(self, cid: int) -> str:
        channel = self.channels.get(cid)
        return channel[0] if channel else f'(channel {cid})'

    def _counts(self) -> None:
        """What the bag should hold per topic (the verified summary's statistics, else
        the rosbag2 metadata record's counts) against what was read."""
        bag = self.bag
        read = bag.counts()
        expected: dict[str, int] | None = None
        if bag.statistics is not None:
            expected, bag.counts_source = {}, 'the summary statistics'
            for cid, n in bag.statistics.channel_message_counts.items():
                topic = self._topic(cid)
                expected[topic] = expected.get(topic, 0) + n
        elif bag.metadata is not None and (
            self.data_verified or (self.data_verified is None and not bag.damage)
        ):
            # Only a metadata record that verified: in a damaged data section it may be
            # the damaged part.
            expected = _metadata_counts(bag.metadata)
            bag.counts_source = 'the rosbag2 metadata record' if expected is not None else None
        bag.expected_counts = expected
        if expected is not None:
            lost = {t: n - read.get(t, 0) for t, n in expected.items() if n > read.get(t, 0)}
            extra = {t: n - expected.get(t, 0) for t, n in read.items() if n > expected.get(t, 0)}
            if extra:
                self._damage(
                    0,
                    'messages',
                    f'more messages than {bag.counts_source} count: {_count_text(extra)}',
                )
            if lost and not bag.damage and not bag.truncated and bag.over_limit is None:
                self._damage(0, 'messages', f'fewer messages than {bag.counts_source} count')
            bag.lost = lost
        elif bag.truncated or self.ends_early or bag.over_limit:
            bag.lost = None  # a cut file (or one not read to its end): how much is not known
        else:
            lost: dict[str, int] = {}
            for entry in bag.damage:
                for topic, n in (entry.lost or {}).items():
                    lost[topic] = lost.get(topic, 0) + n
            unknown = any(d.what in ('chunk', 'record') and not d.lost for d in bag.damage)
            # Messages of a channel whose record is lost cannot be put under a topic.
            unknown = unknown or any(topic.startswith('(channel ') for topic in lost)
            bag.lost = None if unknown else lost

    def _problem(self) -> str:
        bag = self.bag
        parts = [d.describe() for d in bag.damage[:3]]
        if len(bag.damage) > 3:
            parts.append(f'and {len(bag.damage) - 3} more damaged parts')
        if bag.over_limit:
            parts.append(bag.over_limit)
        elif self.ends_early:
            parts.append(self.ends_early)
        elif self.data_end is None and not bag.truncated:
            parts.append('no DataEnd record: the end of the data section is lost')
        if bag.lost:
            parts.append(f'lost in all: {_count_text(bag.lost)} (per {bag.counts_source})')
        elif bag.lost is None and (bag.damage or bag.truncated or self.ends_early):
            parts.append('how many messages are lost is not known (no summary)')
        elif bag.lost is None and bag.over_limit:
            parts.append('how many messages the rest holds is not known')
        if not parts:
            parts.append('the file is not complete')
        if (bag.truncated or self.ends_early) and self.data_end is None:
            parts.append('read up to the last complete chunk')
        return '; '.join(parts)


def _statistics(f: _Fields) -> Statistics:
    message_count, schema_count, channel_count = f.u64(), f.u16(), f.u32()
    attachment_count, metadata_count, chunk_count = f.u32(), f.u32(), f.u32()
    start, end = f.u64(), f.u64()
    size = f.u32()
    if size % 10:
        raise _MalformedError('the statistics do not fit their record')
    counts = {}
    for _ in range(size // 10):
        cid = f.u16()
        counts[cid] = f.u64()
    return Statistics(
        attachment_count=attachment_count,
        channel_count=channel_count,
        channel_message_counts=counts,
        chunk_count=chunk_count,
        message_count=message_count,
        message_end_time=end,
        message_start_time=start,
        metadata_count=metadata_count,
        schema_count=schema_count,
    )


def _metadata_counts(metadata: dict[str, Any]) -> dict[str, int] | None:
    """Per-topic counts of rosbag2's metadata YAML, or None if it has none usable."""
    entries = metadata.get('topics_with_message_count')
    if not isinstance(entries, list):
        return None
    counts: dict[str, int] = {}
    for entry in entries:
        if not isinstance(entry, dict):
            return None
        name = (entry.get('topic_metadata') or {}).get('name')
        n = entry.get('message_count')
        if not isinstance(name, str) or not isinstance(n, int) or n < 0:
            return None
        counts[name] = counts.get(name, 0) + n
    return counts


def open_bag_file(path: Path) -> bytes | mmap.mmap:
    """The bytes of the bag file at ``path``, mapped read-only (nothing is copied into
    memory). Only a regular file is opened, so a FIFO never blocks and ``/dev/zero`` is
    never read: the type is checked before opening (``stat``, through symlinks) and again
    on the file opened (``O_NONBLOCK``: a FIFO put in its place meanwhile does not block).
    Raises :class:`BagError`."""
    try:
        kind = file_kind(os.stat(path).st_mode)
        if kind is None:
            fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
            try:
                info = os.fstat(fd)
                kind = file_kind(info.st_mode)
                if kind is None:
                    if info.st_size == 0:
                        return b''
                    return mmap.mmap(fd, 0, access=mmap.ACCESS_READ)
            finally:
                os.close(fd)
    except OSError as err:
        raise BagError(f'{path}: cannot read: {err.strerror or err}') from None
    raise BagError(f'{path}: not a bag file: it is {kind}, not a regular file')


def read_bag(path: str | os.PathLike) -> Bag:
    """Read and verify all records of an MCAP bag.

    Raises :class:`BagError` when the file cannot be read, is not a regular file, is not
    MCAP, or nothing in it is readable. A file that ends early or is damaged is returned
    with what verified (``complete`` False, ``problem`` and ``damage`` say what is missing
    and why); so is one that holds more than the reader keeps in memory
    (``over_limit``: read up to MAX_KEPT_BYTES of messages).
    """
    path = Path(path)
    data = open_bag_file(path)
    if data[: len(MCAP_MAGIC)] != MCAP_MAGIC:
        raise BagError(f'{path}: not an MCAP file (no MCAP magic at the start)')
    try:
        return _Reader(path, data).read()
    except MemoryError:
        raise BagError(f'{path}: too large to read in the memory there is') from None


def _load_yaml(text: str) -> dict[str, Any] | None:
    """rosbag2's metadata YAML, read within the safe loader's bounds (an alias bomb, a
    document nested 100,000 deep); None when it is not one."""
    try:
        loaded = load_yaml(text)
    except YamlError:
        return None
    if isinstance(loaded, dict) and 'rosbag2_bagfile_information' in loaded:
        loaded = loaded['rosbag2_bagfile_information']
    return loaded if isinstance(loaded, dict) else None


def _channel(
    cid: int,
    topic: str,
    encoding: str,
    metadata: dict[str, str],
    schema: tuple[str, str, bytes] | None,
) -> BagChannel:
    name, schema_encoding, definition = schema if schema is not None else ('', '', b'')
    return BagChannel(
        id=cid,
        topic=topic,
        type_name=name,
        schema_encoding=schema_encoding,
        definition=definition.decode('utf-8', 'replace'),
        message_encoding=encoding,
        qos_profiles=parse_qos_profiles(metadata.get('offered_qos_profiles', '')),
        type_hash=metadata.get('topic_type_hash', ''),
        metadata=dict(metadata),
    )


def recover_bag(source: str | os.PathLike, output: str | os.PathLike) -> Bag:
    """Rewrite what verified of a bag (a killed recorder's, a damaged one) as a complete
    new bag.

    Tools that need the summary (``ros2 bag info``, rosbags, indexed MCAP readers) then
    open it. The output is never an existing file. Returns the bag that was read (its
    ``problem`` and ``lost`` say what the copy lacks).
    """
    from apf_bag.bag_writer import BagWriter

    bag = read_bag(source)
    with BagWriter(output) as writer:
        writer.add_topics_of(bag)
        for message in bag.messages:
            writer.write(message.topic, message.data, message.log_time, message.publish_time)
    return bag
