"""MCAP bags in rosbag2's layout (Jazzy MCAP storage), on top of the ``mcap`` writer.

What goes in the file (docs/bags.md): header profile ``ros2``; one ``ros2msg``
schema per type with the full definition text; one ``cdr`` channel per topic whose
metadata holds ``offered_qos_profiles`` (rosbag2's YAML) and ``topic_type_hash``;
messages with ``log_time`` (receive time), ``publish_time`` and ``sequence`` 0; at the
end a Metadata record ``rosbag2`` / ``serialized_metadata`` (the bag metadata YAML),
then the summary (schemas, channels, Statistics, chunk and metadata indexes).

Every CRC MCAP has is written: each chunk's, the data section's (in DataEnd) and the
summary's (in the Footer), so ``bag_reader.read_bag`` can tell a damaged bag.

Fault safety: messages are gathered in chunks of at most ``chunk_size`` bytes
(uncompressed); a chunk is also closed when the recording's time has advanced
``flush_log_interval`` seconds since the last close (the messages' log time, or the times
given to :meth:`BagWriter.mark_time`: the recorder gives each ``/clock`` it writes, so a
mission flown at 15x real time still gets a chunk every 0.1 s of its sim time), and
every ``flush_interval`` seconds of wall time by :meth:`BagWriter.flush_if_due` (sim time
can stand still). Each closed chunk and its message indexes go to the file with
unbuffered writes, so a process killed with SIGKILL leaves every closed chunk complete on
disk: it loses at most the chunk it was filling (at most ``chunk_size`` bytes of
messages, less than ``flush_log_interval`` of the recording's time and ``flush_interval``
seconds of wall time) plus the summary, which readers that scan the data section
(``bag_reader.read_bag``, the mcap stream reader) do without. A write that fails (disk
full) leaves the file cut after its last complete record, or no file at all when not one
message had reached the disk.
"""

from __future__ import annotations

import errno
import os
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from apf_bag.msg_definitions import full_definition

PROFILE = 'ros2'
MESSAGE_ENCODING = 'cdr'
SCHEMA_ENCODING = 'ros2msg'
METADATA_NAME = 'rosbag2'
METADATA_KEY = 'serialized_metadata'
BAG_VERSION = 9
DEFAULT_CHUNK_SIZE = 512 * 1024
DEFAULT_FLUSH_INTERVAL = 1.0  # s of wall time
# s of log time: a killed recorder loses less than this of the recording, whatever the
# real-time factor of the sim time it records.
DEFAULT_FLUSH_LOG_INTERVAL = 0.1
LIBRARY = 'apf_bag bag_writer (rosbag2 mcap layout)'

# rosbag2 writes an infinite duration as the largest rmw_time_t it can express.
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}


class BagError(Exception):
    """A bag cannot be created, written or read; the message says why and names the file."""


def default_qos_profile(**overrides: Any) -> dict[str, Any]:
    """A QoS profile as rosbag2 writes it (string policies, durations as {sec, nsec})."""
    profile: dict[str, Any] = {
        'history': 'keep_last',
        'depth': 10,
        'reliability': 'reliable',
        'durability': 'volatile',
        'deadline': dict(INFINITE_DURATION),
        'lifespan': dict(INFINITE_DURATION),
        'liveliness': 'automatic',
        'liveliness_lease_duration': dict(INFINITE_DURATION),
        'avoid_ros_namespace_conventions': False,
    }
    profile.update(overrides)
    return profile


def qos_profiles_yaml(profiles: Iterable[Mapping[str, Any]]) -> str:
    """``offered_qos_profiles`` channel metadata: a YAML list of profiles, keys in order."""
    profiles = [dict(p) for p in profiles]
    if not profiles:
        return ''
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False)


def parse_qos_profiles(text: str) -> list[dict[str, Any]]:
    """The inverse of :func:`qos_profiles_yaml`; malformed text gives an empty list."""
    try:
        loaded = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return [p for p in loaded if isinstance(p, dict)] if isinstance(loaded, list) else []


class _UnbufferedFile:
    """A write-only file for the mcap writer: every write goes straight to the OS.

    No user-space buffer means a SIGKILL cannot lose bytes the writer already wrote; the
    position is tracked here because the writer asks ``tell()`` between records.
    """

    def __init__(self, path: Path) -> None:
        # 'x': never overwrite an existing bag, even if one appears after our check.
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._position = 0
        self.path = path

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
            self._position += written
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        # Nothing is buffered here; the kernel holds written pages even if we are killed.
        pass

    def fileno(self) -> int:
        return self._fd

    def cut(self, size: int) -> None:
        """Drop what a failed write left after ``size`` bytes (half a record)."""
        os.ftruncate(self._fd, size)
        self._position = size

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    qos_profiles: list[dict[str, Any]]
    type_hash: str
    message_count: int = 0


@dataclass
class BagStatistics:
    """What has been written so far (for progress logs)."""

    message_count: int = 0
    bytes_received: int = 0
    topics: dict[str, int] = field(default_factory=dict)


def _describe_os_error(err: OSError, path: Path) -> str:
    if err.errno == errno.ENOSPC:
        return f'{path}: disk full (no space left on device)'
    if err.errno == errno.EEXIST:
        return f'{path}: exists already; not overwriting a bag'
    if err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f'{path}: not writable ({err.strerror})'
    return f'{path}: cannot create or write the bag: {err.strerror or err}'


class BagWriter:
    """Write one rosbag2-compatible ``.mcap`` file.

    ``BagWriter(path)`` creates the file (never overwrites one: :class:`BagError`) and its
    parent folders. ``add_topic`` once per topic, ``write`` per message, ``close`` at the
    end (also from ``with``). Any OS error (disk full, unwritable path) is raised as
    :class:`BagError` with the path and the reason; after a write error the writer is
    closed and further writes raise again.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        compression: str = 'zstd',
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_interval: float = DEFAULT_FLUSH_INTERVAL,
        flush_log_interval: float = DEFAULT_FLUSH_LOG_INTERVAL,
        ros_distro: str = 'jazzy',
    ) -> None:
        self.path = Path(path)
        if compression not in ('zstd', 'lz4', 'none', ''):
            raise BagError(f'unknown compression {compression!r} (zstd, lz4 or none)')
        self.compression = '' if compression == 'none' else compression
        self.flush_interval = flush_interval
        self._flush_log_ns = int(flush_log_interval * 1e9)
        self.ros_distro = ros_distro
        if self.path.exists():
            raise BagError(f'{self.path}: exists already; not overwriting a bag')
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            reason = 'a file is in the way' if err.errno == errno.EEXIST else err.strerror
            raise BagError(
                f'{self.path}: cannot create folder {self.path.parent}: {reason}'
            ) from None
        try:
            self._file = _UnbufferedFile(self.path)
        except OSError as err:
            raise BagError(_describe_os_error(err, self.path)) from None
        kind = {
            'zstd': CompressionType.ZSTD,
            'lz4': CompressionType.LZ4,
            '': CompressionType.NONE,
        }[self.compression]
        self._writer = Writer(
            self._file, chunk_size=chunk_size, compression=kind, enable_data_crcs=True
        )
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._last_flush = time.monotonic()
        self._last_flush_log: int | None = None  # log (or marked) time at the last flush, ns
        self._marked = False  # mark_time() gives the times to flush by
        self._unflushed = 0  # messages not yet in a chunk on disk
        self._on_disk = 0  # messages in chunks on disk
        self._closed = False
        self.statistics = BagStatistics()
        self._guarded(lambda: self._writer.start(profile=PROFILE, library=LIBRARY))

    # -- writing -------------------------------------------------------------------------

    def _guarded(self, action):
        if self._closed:
            raise BagError(f'{self.path}: bag is closed')
        start = self._file.tell()
        try:
            return action()
        except OSError as err:
            raise BagError(f'{_describe_os_error(err, self.path)}; {self._abort(start)}') from None

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> type name of the topics added so far."""
        return {name: t.type_name for name, t in self._topics.items()}

    def add_topics_of(self, bag: Any) -> None:
        """Register every topic of a read bag (:class:`apf_bag.bag_reader.Bag`) as it was
        recorded: type, QoS, type hash and definition (for copies and rewrites of it)."""
        for topic, channel in bag.channels.items():
            self.add_topic(
                topic,
                channel.type_name,
                channel.qos_profiles,
                channel.type_hash,
                definition=channel.definition,
            )

    def add_topic(
        self,
        topic: str,
        type_name: str,
        qos_profiles: Iterable[Mapping[str, Any]] = (),
        type_hash: str = '',
        definition: str | None = None,
    ) -> None:
        """Register a topic (a channel, and its type's schema the first time).

        ``definition`` defaults to the rosbag2 full text from the installed .msg files.
        """
        if topic in self._topics:
            return
        if type_name not in self._schemas:
            text = full_definition(type_name) if definition is None else definition
            self._schemas[type_name] = self._guarded(
                lambda: self._writer.register_schema(
                    name=type_name, encoding=SCHEMA_ENCODING, data=text.encode('utf-8')
                )
            )
        profiles = [dict(p) for p in qos_profiles]
        metadata = {
            'offered_qos_profiles': qos_profiles_yaml(profiles),
            'topic_type_hash': type_hash,
        }
        channel_id = self._guarded(
            lambda: self._writer.register_channel(
                topic=topic,
                message_encoding=MESSAGE_ENCODING,
                schema_id=self._schemas[type_name],
                metadata=metadata,
            )
        )
        self._topics[topic] = _Topic(topic, type_name, channel_id, profiles, type_hash)
        self.statistics.topics[topic] = 0

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Append one serialized (CDR) message of a topic added before."""
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f'{self.path}: topic {topic!r} was not added')
        log_time_ns = max(0, int(log_time_ns))
        publish = log_time_ns if publish_time_ns is None else max(0, int(publish_time_ns))
        before = self._file.tell()
        self._guarded(
            lambda: self._writer.add_message(
                channel_id=entry.channel_id,
                log_time=log_time_ns,
                data=bytes(data),
                publish_time=publish,
                sequence=0,
            )
        )
        self._unflushed += 1
        if self._file.tell() != before:  # the chunk was full: the writer closed it
            self._chunk_written()
        entry.message_count += 1
        self.statistics.message_count += 1
        self.statistics.bytes_received += len(data)
        self.statistics.topics[topic] = entry.message_count
        self._start_ns = (
            log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        )
        self._end_ns = max(self._end_ns, log_time_ns)
        if not self._marked:
            self._flush_at(log_time_ns)

    def mark_time(self, time_ns: int) -> None:
        """The recording's own time is ``time_ns`` now (a ``/clock`` message was written):
        from the first call on, chunks are closed every ``flush_log_interval`` of these
        times instead of the log times. A recorder under load takes its topics late,
        while its clock (the newest ``/clock``) is current; times from the stream itself
        make everything up to the flush durable, however late it was taken."""
        self._marked = True
        self._flush_at(int(time_ns))

    def _flush_at(self, time_ns: int) -> None:
        if self._last_flush_log is None or time_ns < self._last_flush_log:
            self._last_flush_log = time_ns  # the first time, or time went back
        elif time_ns - self._last_flush_log >= self._flush_log_ns:
            self.flush()
            self._last_flush_log = time_ns

    def flush(self) -> None:
        """Close the chunk being filled and put it on disk (costs some compression)."""
        before = self._file.tell()
        self._guarded(self._writer.flush)
        self._last_flush = time.monotonic()
        if self._file.tell() != before:
            self._chunk_written()

    def _chunk_written(self) -> None:
        self._on_disk += self._unflushed
        self._unflushed = 0

    def flush_if_due(self) -> bool:
        """:meth:`flush` when ``flush_interval`` seconds passed since the last one."""
        if self._closed or time.monotonic() - self._last_flush < self.flush_interval:
            return False
        self.flush()
        return True

    # -- closing -------------------------------------------------------------------------

    def metadata(self) -> dict[str, Any]:
        """The rosbag2 bag metadata (version 9), as ``ros2 bag info`` reads it."""
        start = self._start_ns or 0
        duration = max(0, self._end_ns - start)
        count = self.statistics.message_count
        return {
            'version': BAG_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': t.name,
                        'type': t.type_name,
                        'serialization_format': MESSAGE_ENCODING,
                        'offered_qos_profiles': [dict(q) for q in t.qos_profiles],
                        'type_description_hash': t.type_hash,
                    },
                    'message_count': t.message_count,
                }
                for t in self._topics.values()
            ],
            # Chunk compression is MCAP's own; rosbag2's compression fields mean file or
            # message compression on top of the storage, which is not used.
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.path.name],
            'files': [
                {
                    'path': self.path.name,
                    'starting_time': {'nanoseconds_since_epoch': start},
                    'duration': {'nanoseconds': duration},
                    'message_count': count,
                }
            ],
            'custom_data': {},
            'ros_distro': self.ros_distro,
        }

    def close(self) -> None:
        """Write the rosbag2 Metadata record and the summary, and close the file."""
        if self._closed:
            return
        text = yaml.safe_dump(self.metadata(), default_flow_style=False, sort_keys=False)

        def finish() -> None:
            self._writer.add_metadata(METADATA_NAME, {METADATA_KEY: text})
            self._writer.finish()

        self._guarded(finish)
        self._closed = True
        self._file.close()

    def _abort(self, good_size: int) -> str:
        """After a write error: stop writing and keep what is on disk up to the last
        complete record (``good_size`` bytes), or remove the file when not one message
        had reached it. Says which of the two."""
        self._closed = True
        kept = self._on_disk
        try:
            if kept == 0:
                self._file.close()
                self.path.unlink(missing_ok=True)
                return 'not one message had reached the disk: the file is removed'
            self._file.cut(good_size)
        except OSError:
            pass
        finally:
            self._file.close()
        return f'the bag keeps the {kept} messages already on disk (readable up to there)'

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        if not self._closed:
            self.close()
