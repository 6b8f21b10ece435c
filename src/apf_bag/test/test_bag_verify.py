"""The reader checks every CRC and says what is damaged, decompresses a piece at a time and
keeps no more than its limit; the writer stores the CRCs, closes chunks on sim time, and
leaves no empty file when the disk is full from the start."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from apf_bag import bag_reader
from apf_bag.bag_reader import MAX_CHUNK_BYTES, read_bag, recover_bag
from apf_bag.bag_writer import BagError, BagWriter
from apf_bag.recorder import clock_time_ns

MS = 1_000_000  # ns


def odometry(k: int) -> bytes:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = k // 100, (k % 100) * 10 * MS
    msg.pose.pose.position.x = float(k)
    return serialize_message(msg)


def write(path: Path, count: int = 300, **options) -> Path:
    """``count`` odometry messages 10 ms apart and a status every 10th; log time = stamp."""
    with BagWriter(path, **options) as bag:
        bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry')
        bag.add_topic('/status', 'std_msgs/msg/String')
        for k in range(count):
            bag.write('/quad/odom', odometry(k), k * 10 * MS)
            if k % 10 == 0:
                bag.write('/status', serialize_message(String(data=f'k {k}')), k * 10 * MS)
    return path


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of each record of an intact file."""
    out, pos = [], 8
    while pos < len(data) - 8:
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        out.append((pos, data[pos], length))
        pos += 9 + length
    return out


def chunks_of(data: bytes) -> list[tuple[int, int, int]]:
    return [r for r in records(data) if r[1] == 0x06]


@pytest.fixture
def bag_file(tmp_path) -> Path:
    return write(tmp_path / 'good.mcap')


def test_an_intact_bag_verifies_every_crc(bag_file):
    data = bag_file.read_bytes()
    data_end = next(r for r in records(data) if r[1] == 0x0F)
    (stored,) = struct.unpack_from('<I', data, data_end[0] + 9)
    assert stored != 0  # the data section CRC is written
    bag = read_bag(bag_file)
    assert bag.complete and not bag.damage and bag.problem is None
    assert bag.lost == {} and bag.counts() == {'/quad/odom': 300, '/status': 30}
    assert bag.statistics.chunk_count == len(chunks_of(data)) > 5  # closed on log time


def test_a_damaged_chunk_is_skipped_located_and_counted(bag_file, tmp_path):
    data = bytearray(bag_file.read_bytes())
    offset, _, length = chunks_of(bytes(data))[3]
    data[offset + 9 + length - 5] ^= 0x10  # in its compressed records
    damaged = tmp_path / 'flip.mcap'
    damaged.write_bytes(bytes(data))
    bag = read_bag(damaged)
    assert not bag.complete and bag.damaged and not bag.truncated
    (entry,) = bag.damage
    assert (entry.what, entry.chunk, entry.offset) == ('chunk', 3, offset)
    assert entry.lost and set(entry.lost) <= {'/quad/odom', '/status'}
    assert bag.lost == entry.lost  # the summary's counts agree with the message indexes
    counts = bag.counts()
    assert counts['/quad/odom'] + bag.lost['/quad/odom'] == 300
    assert f'chunk 3 at offset {offset}' in bag.problem
    assert 'lost in all' in bag.problem
    # Everything else is read, in order, as written.
    xs = [deserialize_message(m.data, Odometry).pose.pose.position.x for m in bag.on('/quad/odom')]
    assert xs == sorted(xs) and set(xs) < {float(k) for k in range(300)}


def test_a_bit_flip_outside_the_chunks_is_caught_by_the_data_section_crc(bag_file, tmp_path):
    data = bytearray(bag_file.read_bytes())
    metadata = next(r for r in records(bytes(data)) if r[1] == 0x0C)
    data[metadata[0] + 40] ^= 0x01  # inside the rosbag2 metadata YAML
    damaged = tmp_path / 'meta.mcap'
    damaged.write_bytes(bytes(data))
    bag = read_bag(damaged)
    assert not bag.complete
    assert [d.what for d in bag.damage] == ['data section']
    assert len(bag.messages) == 330  # the chunks verified: every message is there


def test_a_damaged_summary_is_not_used(bag_file, tmp_path):
    data = bytearray(bag_file.read_bytes())
    data[-8 - 29 - 40] ^= 0x04  # in the summary, before the footer
    damaged = tmp_path / 'summary.mcap'
    damaged.write_bytes(bytes(data))
    bag = read_bag(damaged)
    assert not bag.complete and bag.statistics is None
    assert [d.what for d in bag.damage] == ['summary']
    assert len(bag.messages) == 330


def test_a_huge_length_costs_no_memory_and_reading_goes_on(bag_file, tmp_path):
    data = bytearray(bag_file.read_bytes())
    offset = chunks_of(bytes(data))[2][0]
    data[offset + 1 : offset + 9] = struct.pack('<Q', 2**63)
    damaged = tmp_path / 'huge.mcap'
    damaged.write_bytes(bytes(data))
    bag = read_bag(damaged)
    assert 'damaged length' in bag.problem and bag.messages_lost > 0
    assert len(bag.messages) + bag.messages_lost == 330


def test_a_declared_uncompressed_size_over_the_limit_is_refused(bag_file, tmp_path):
    data = bytearray(bag_file.read_bytes())
    offset = chunks_of(bytes(data))[1][0]
    data[offset + 9 + 16 : offset + 9 + 24] = struct.pack('<Q', MAX_CHUNK_BYTES + 1)
    damaged = tmp_path / 'big.mcap'
    damaged.write_bytes(bytes(data))
    bag = read_bag(damaged)
    (entry,) = bag.damage
    assert entry.chunk == 1 and 'over the limit' in entry.detail


def test_a_cut_file_reads_up_to_its_last_complete_chunk(bag_file, tmp_path):
    data = bag_file.read_bytes()
    offset, _, length = chunks_of(data)[5]
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[: offset + 9 + length // 2])
    bag = read_bag(cut)
    assert bag.truncated and not bag.damaged and not bag.complete
    assert bag.lost is None and 'cut short' in bag.problem
    first_five = read_bag(bag_file).messages[: len(bag.messages)]
    assert [m.data for m in bag.messages] == [m.data for m in first_five]


def test_recover_copies_what_verified_into_a_complete_bag(bag_file, tmp_path):
    data = bytearray(bag_file.read_bytes())
    offset, _, length = chunks_of(bytes(data))[4]
    data[offset + 9 + length - 3] ^= 0x80
    damaged = tmp_path / 'd.mcap'
    damaged.write_bytes(bytes(data))
    source = recover_bag(damaged, tmp_path / 'fixed.mcap')
    fixed = read_bag(tmp_path / 'fixed.mcap')
    assert source.damaged and fixed.complete
    assert len(fixed.messages) == 330 - source.messages_lost


def test_chunks_close_on_log_time_whatever_the_wall_clock(tmp_path):
    path = tmp_path / 'live.mcap'
    bag = BagWriter(path, flush_interval=3600.0, flush_log_interval=0.1)
    bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry')
    for k in range(26):  # 0.25 s of log time at 10 ms
        bag.write('/quad/odom', odometry(k), k * 10 * MS)
    snapshot = tmp_path / 'snapshot.mcap'
    snapshot.write_bytes(path.read_bytes())  # what a SIGKILL now would leave
    kept = read_bag(snapshot)
    # Chunks closed at 0.1 s and 0.2 s: at most 0.1 s of log time is not on disk yet.
    assert 20 < len(kept.messages) <= 26
    assert (25 - len(kept.messages) + 1) * 10 * MS <= 100 * MS
    bag.close()


def test_marked_clock_times_close_the_chunks(tmp_path):
    path = tmp_path / 'marked.mcap'
    bag = BagWriter(path, flush_interval=3600.0, flush_log_interval=0.1)
    bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry')
    for k in range(31):
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = k // 100, (k % 100) * 10 * MS
        data = serialize_message(clock)
        # Log time stands still (a recorder whose clock is ahead); the stream's own
        # /clock times close the chunks.
        bag.write('/clock', data, 0)
        bag.mark_time(clock_time_ns(data))
        bag.write('/quad/odom', odometry(k), 0)
    snapshot = tmp_path / 'snapshot.mcap'
    snapshot.write_bytes(path.read_bytes())
    kept = read_bag(snapshot)
    assert len(kept.on('/quad/odom')) >= 30 - 10  # up to the /clock of 0.3 s, less 0.1 s
    bag.close()


def test_clock_time_is_read_from_cdr():
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 12, 345
    assert clock_time_ns(serialize_message(clock)) == 12_000_000_345
    assert clock_time_ns(b'\x00\x01') is None


def fill_with_dev_full(bag: BagWriter) -> None:
    full = os.open('/dev/full', os.O_WRONLY)
    os.dup2(full, bag._file.fileno())
    os.close(full)


def test_a_disk_full_before_any_chunk_leaves_no_file(tmp_path):
    path = tmp_path / 'empty.mcap'
    bag = BagWriter(path)
    bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry')
    fill_with_dev_full(bag)
    with pytest.raises(BagError, match=r'disk full.*file is removed'):
        bag.write('/quad/odom', odometry(0), 0)
        bag.flush()
    assert not path.exists()


def test_a_disk_full_mid_recording_keeps_the_chunks_on_disk(tmp_path):
    path = tmp_path / 'half.mcap'
    bag = BagWriter(path, flush_log_interval=0.1)
    bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry')
    for k in range(50):  # 0.5 s: four chunks on disk
        bag.write('/quad/odom', odometry(k), k * 10 * MS)
    size = path.stat().st_size
    fill_with_dev_full(bag)
    with pytest.raises(BagError, match=r'disk full.*keeps the'):
        for k in range(50, 100):
            bag.write('/quad/odom', odometry(k), k * 10 * MS)
    kept = read_bag(path)
    assert path.stat().st_size == size  # no half record after the last complete one
    assert kept.truncated and not kept.damaged
    assert [m.data for m in kept.messages] == [odometry(k) for k in range(len(kept.messages))]


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_records_split_between_decompressed_pieces_are_read_whole(tmp_path, compression):
    """One chunk of 3.5 MB, messages of many sizes (up to 1.2 MB, over a piece): each read
    as written, though pieces of 1 MiB cut records anywhere."""
    sizes = [1, 7, 5000, 1_200_000, 3, 700_000, 65_536, 1_048_576, 11, 400_000]
    written = [bytes([k % 251]) * size for k, size in enumerate(sizes * 2)]
    path = tmp_path / 'pieces.mcap'
    with BagWriter(path, compression=compression, chunk_size=16 * 2**20) as bag:
        bag.add_topic('/blob', 'std_msgs/msg/String')
        for k, data in enumerate(written):
            bag.write('/blob', data, k * MS)
    read = read_bag(path)
    assert read.complete, read.problem
    assert [m.data for m in read.messages] == written
    assert [m.log_time for m in read.messages] == [k * MS for k in range(len(written))]


def test_a_bag_over_the_memory_limit_is_read_up_to_it_and_says_so(tmp_path, monkeypatch):
    path = write(tmp_path / 'run.mcap', count=3000)
    whole = read_bag(path)
    monkeypatch.setattr(bag_reader, 'MAX_KEPT_BYTES', 200_000)
    bag = read_bag(path)
    assert not bag.complete and bag.over_limit and not bag.damage and bag.lost is None
    assert 0 < len(bag.messages) < len(whole.messages)
    assert [m.data for m in bag.messages] == [m.data for m in whole.messages[: len(bag.messages)]]
    assert bag.over_limit in bag.problem and '\n' not in bag.problem
    kept = sum(len(m.data) + bag_reader.MESSAGE_COST for m in bag.messages)
    assert kept <= 200_000
    monkeypatch.setattr(bag_reader, 'MAX_KEPT_BYTES', 2**30)
    monkeypatch.setattr(bag_reader, 'MAX_KEPT_RECORDS', 100)
    counted = read_bag(path)
    assert counted.over_limit and '100 messages' in counted.over_limit
    assert 0 < len(counted.messages) <= 100 - 4  # two schemas and two channels kept too


def test_a_chunk_with_a_record_a_chunk_cannot_hold_is_damaged(tmp_path):
    """A chunk holds schemas, channels and messages: anything else (here the header record)
    is a malformed chunk, whose CRC verified."""
    import zlib

    inner = b'\x01' + struct.pack('<Q', 8) + struct.pack('<I', 0) * 2
    body = struct.pack('<QQQI', 0, 0, len(inner), zlib.crc32(inner))
    body += struct.pack('<I', 0) + struct.pack('<Q', len(inner)) + inner
    chunk = b'\x06' + struct.pack('<Q', len(body)) + body
    header = b'\x01' + struct.pack('<Q', 8) + struct.pack('<I', 0) * 2
    end = b'\x0f' + struct.pack('<Q', 4) + struct.pack('<I', 0)
    footer = b'\x02' + struct.pack('<Q', 20) + bytes(20)
    path = tmp_path / 'odd_chunk.mcap'
    magic = b'\x89MCAP0\r\n'
    path.write_bytes(magic + header + chunk + end + footer + magic)
    bag = read_bag(path)
    (damage,) = bag.damage
    assert 'a header record inside it' in damage.detail and not bag.complete
