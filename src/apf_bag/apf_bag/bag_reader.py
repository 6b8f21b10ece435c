"""Read an MCAP bag front to back, also one whose recorder was killed.

The summary at the end of an MCAP file is only an index: every schema, channel and
message is also in the data section. Reading the records in order (the ``mcap`` stream
reader) therefore needs no summary, and a file cut off by SIGKILL reads up to its last
complete chunk: :attr:`Bag.truncated` tells, :attr:`Bag.problem` says where it stopped.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader

from apf_bag.bag_writer import METADATA_KEY, METADATA_NAME, BagError, parse_qos_profiles

MCAP_MAGIC = b'\x89MCAP0\r\n'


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


@dataclass
class BagMessage:
    topic: str
    log_time: int  # ns, receive time on the recorder's clock
    publish_time: int  # ns
    data: bytes  # CDR
    channel: BagChannel


@dataclass
class Bag:
    """Everything a bag holds, in file order."""

    path: Path
    profile: str = ''
    library: str = ''
    channels: dict[str, BagChannel] = field(default_factory=dict)
    messages: list[BagMessage] = field(default_factory=list)
    metadata: dict[str, Any] | None = None  # rosbag2's serialized_metadata, if written
    statistics: Statistics | None = None
    complete: bool = False  # the footer was read: the file was closed properly
    problem: str | None = None  # why reading stopped early

    @property
    def truncated(self) -> bool:
        return not self.complete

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


def _records(path: Path) -> Iterator[Any]:
    with path.open('rb') as stream:
        yield from StreamReader(stream, skip_magic=False).records


def read_bag(path: str | os.PathLike) -> Bag:
    """Read all records of an MCAP bag.

    Raises :class:`BagError` when the file cannot be read, is not MCAP or holds no MCAP
    header. A file that ends early or is damaged after the header is returned with what
    was read before the damage (``complete`` False, ``problem`` set).
    """
    path = Path(path)
    try:
        with path.open('rb') as stream:
            magic = stream.read(len(MCAP_MAGIC))
    except OSError as err:
        raise BagError(f'{path}: cannot read: {err.strerror or err}') from None
    if magic != MCAP_MAGIC:
        raise BagError(f'{path}: not an MCAP file (no MCAP magic at the start)')
    bag = Bag(path=path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, BagChannel] = {}
    seen_header = False
    try:
        for record in _records(path):
            if isinstance(record, Header):
                seen_header = True
                bag.profile, bag.library = record.profile, record.library
            elif isinstance(record, Schema):
                schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                if record.id not in channels:
                    channels[record.id] = _channel(record, schemas.get(record.schema_id))
                    bag.channels.setdefault(record.topic, channels[record.id])
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    continue
                bag.messages.append(
                    BagMessage(
                        channel.topic,
                        record.log_time,
                        record.publish_time,
                        bytes(record.data),
                        channel,
                    )
                )
            elif isinstance(record, Metadata):
                if record.name == METADATA_NAME and METADATA_KEY in record.metadata:
                    bag.metadata = _load_yaml(record.metadata[METADATA_KEY])
            elif isinstance(record, Statistics):
                bag.statistics = record
            elif isinstance(record, Footer):
                bag.complete = True
    except InvalidMagic:
        if not seen_header:
            raise BagError(f'{path}: not an MCAP file') from None
        bag.problem = 'bad MCAP magic at the end of the file'
    except (McapError, ValueError, KeyError, EOFError, OSError) as err:
        bag.problem = _describe(err)
    except Exception as err:  # damaged compressed data and the like: keep what was read
        bag.problem = _describe(err)
    if not seen_header:
        raise BagError(f'{path}: not a readable MCAP file ({bag.problem or "no header"})')
    if not bag.complete and bag.problem is None:
        bag.problem = 'the file ends before its footer'
    return bag


def _describe(err: Exception) -> str:
    name = type(err).__name__
    if name == 'EndOfFile':
        return (
            'the file ends inside a record (recorder killed?); read up to the last complete chunk'
        )
    return f'damaged after the last readable record ({name}: {err})'


def _load_yaml(text: str) -> dict[str, Any] | None:
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    if isinstance(loaded, dict) and 'rosbag2_bagfile_information' in loaded:
        loaded = loaded['rosbag2_bagfile_information']
    return loaded if isinstance(loaded, dict) else None


def _channel(record: Channel, schema: Schema | None) -> BagChannel:
    metadata = dict(record.metadata)
    return BagChannel(
        id=record.id,
        topic=record.topic,
        type_name=schema.name if schema is not None else '',
        schema_encoding=schema.encoding if schema is not None else '',
        definition=bytes(schema.data).decode('utf-8', 'replace') if schema is not None else '',
        message_encoding=record.message_encoding,
        qos_profiles=parse_qos_profiles(metadata.get('offered_qos_profiles', '')),
        type_hash=metadata.get('topic_type_hash', ''),
        metadata=metadata,
    )


def recover_bag(source: str | os.PathLike, output: str | os.PathLike) -> Bag:
    """Rewrite what is readable of a bag (a killed recorder's) as a complete new bag.

    Tools that need the summary (``ros2 bag info``, rosbags, indexed MCAP readers) then
    open it. The output is never an existing file. Returns the bag that was read.
    """
    from apf_bag.bag_writer import BagWriter

    bag = read_bag(source)
    with BagWriter(output) as writer:
        writer.add_topics_of(bag)
        for message in bag.messages:
            writer.write(message.topic, message.data, message.log_time, message.publish_time)
    return bag
