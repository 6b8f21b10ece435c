"""40 damaged copies of one small flight bag: cut at many offsets, bits flipped in chunks, in
the summary and in metadata records, record lengths made huge, regions zeroed.

For each the reader, ``apf_analyze`` (in-process for most, as the command for a few) and
``apf_play`` either read it as not complete, with the damage described and the messages
read all true to the original (and, where the bag says how many were lost, read + lost =
the original's counts), or refuse it in one line with their exit status; never a
traceback, never ``complete: true`` with data other than the original's.
"""

from __future__ import annotations

import json
import math
import random
import resource
import struct
import subprocess
import sys
import tracemalloc
from collections import Counter
from pathlib import Path

import hostile_bags
import pytest
import zstandard
from builtin_interfaces.msg import Time
from flight_bag import write_flight_bag
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from apf_analysis.analyze import AnalysisError, analyze_bag
from apf_bag import bag_reader
from apf_bag.bag_reader import read_bag
from apf_bag.bag_writer import BagError

BIN = Path(sys.executable).parent
CHUNK, MESSAGE_INDEX, METADATA, DATA_END, HEADER = 0x06, 0x07, 0x0C, 0x0F, 0x01


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of every record of an intact MCAP file."""
    out, pos = [], 8
    while pos < len(data) - 8:
        opcode = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        out.append((pos, opcode, length))
        pos += 9 + length
    return out


def flip(data: bytearray, offset: int, bit: int = 3) -> bytearray:
    data[offset] ^= 1 << bit
    return data


def changed_records(original: bytes, damaged: bytearray, start: int, end: int) -> bytearray | None:
    """``damaged`` if its flip in a chunk's compressed records (``start:end``) changes what they
    decompress to (or breaks them), else None. The bag's messages hold CDR padding bytes
    that differ run to run, so the compressed stream, and where a flip lands in it,
    differ too; a few zstd bits decompress to the same records whatever they are."""
    try:
        after = zstandard.ZstdDecompressor().decompressobj().decompress(damaged[start:end])
    except zstandard.ZstdError:
        return damaged
    before = zstandard.ZstdDecompressor().decompressobj().decompress(original[start:end])
    return None if after == before else damaged


def set_length(data: bytearray, offset: int, length: int) -> bytearray:
    data[offset + 1 : offset + 9] = struct.pack('<Q', length)
    return data


def zero(data: bytearray, offset: int, size: int) -> bytearray:
    data[offset : offset + size] = bytes(len(data[offset : offset + size]))
    return data


def damaged_copies(original: bytes) -> list[tuple[str, bytes]]:
    """The 40 cases, each (name, bytes); deterministic."""
    rng = random.Random(20261216)
    layout = records(original)
    chunks = [r for r in layout if r[1] == CHUNK]
    indexes = [r for r in layout if r[1] == MESSAGE_INDEX]
    data_end = next(r for r in layout if r[1] == DATA_END)
    summary = [r for r in layout if r[0] > data_end[0]]
    metadata = next(r for r in layout if r[1] == METADATA)
    size = len(original)
    cases: list[tuple[str, bytes]] = []

    def add(name: str, data: bytes | bytearray) -> None:
        cases.append((name, bytes(data)))

    # 10 cuts: in the header, inside chunks, between records, in the summary, the footer.
    cuts = {
        'in the magic': 5,
        'in the header': 20,
        'inside the first chunk': chunks[0][0] + 100,
        'at the start of the 4th chunk': chunks[3][0],
        'inside the 11th chunk': chunks[10][0] + 40,
        'after the last chunk': chunks[-1][0] + 9 + chunks[-1][2],
        'inside DataEnd': data_end[0] + 5,
        'inside the summary': summary[2][0] + 3,
    }
    for where, offset in cuts.items():
        add(f'cut {where}', original[:offset])
    add('cut 3 bytes before the end', original[:-3])
    add('cut inside the footer', original[:-20])
    # 8 bit flips in chunks: their compressed data, their headers (time, size, CRC).
    for chunk in rng.sample(chunks[1:], 4):
        # Into the compressed records, past the chunk's header (times, size, CRC, the
        # compression's name and the records' length): a flip there is a chunk's damage.
        (name_length,) = struct.unpack_from('<I', original, chunk[0] + 9 + 28)
        records_at = 9 + 28 + 4 + name_length + 8
        damaged = None
        while damaged is None:  # a flip the chunk's records show (a few do not: see below)
            offset = chunk[0] + records_at + rng.randrange(chunk[2] - (records_at - 9))
            damaged = changed_records(
                original,
                flip(bytearray(original), offset),
                chunk[0] + records_at,
                chunk[0] + 9 + chunk[2],
            )
        add(f'bit flip in the data of the chunk at {chunk[0]}', damaged)
    add('bit flip in the first chunk (the schemas)', flip(bytearray(original), chunks[0][0] + 200))
    add('bit flip in a chunk CRC', flip(bytearray(original), chunks[5][0] + 9 + 24))
    add('bit flip in a chunk start time', flip(bytearray(original), chunks[6][0] + 9 + 2))
    add('uncompressed size of a chunk made huge', set_at(original, chunks[7][0] + 9 + 16, 2**40))
    # 5 bit flips in the summary section and the footer.
    for record in rng.sample(summary[:-1], 3):
        add(
            f'bit flip in the summary record at {record[0]}',
            flip(bytearray(original), record[0] + 12),
        )
    add('bit flip in the footer CRC', flip(bytearray(original), size - 8 - 2))
    add('bit flip in the closing magic', flip(bytearray(original), size - 4))
    # 5 bit flips in metadata records: rosbag2 metadata, header, message indexes.
    add('bit flip in the rosbag2 metadata', flip(bytearray(original), metadata[0] + 60))
    add('bit flip in the header', flip(bytearray(original), 8 + 9 + 2))
    for index in rng.sample(indexes, 3):
        add(
            f'bit flip in the message index at {index[0]}',
            flip(bytearray(original), index[0] + 20),
        )
    # 7 huge or wrong record lengths.
    add('huge length of a chunk', set_length(bytearray(original), chunks[4][0], 2**63 - 1))
    add('huge length of the header', set_length(bytearray(original), 8, 2**62))
    add('huge length of a message index', set_length(bytearray(original), indexes[9][0], 2**40))
    add('huge length of the metadata', set_length(bytearray(original), metadata[0], size * 10))
    add('huge length of a summary record', set_length(bytearray(original), summary[1][0], 2**50))
    add('short length of a chunk', set_length(bytearray(original), chunks[8][0], 100))
    # The metadata record claiming the chunk after it: not one of its messages may vanish.
    swallowing = chunks[-1][0] + 9 + chunks[-1][2] - (metadata[0] + 9)
    add(
        'metadata length over the last chunk',
        set_length(bytearray(original), metadata[0], swallowing),
    )
    # 5 zeroed regions.
    for offset, length in (
        (chunks[2][0], 64),
        (chunks[12][0] + 30, 2000),
        (rng.randrange(8, size - 600), 512),
        (data_end[0] - 40, 80),
        (size - 300, 300),
    ):
        add(f'{length} bytes zeroed at {offset}', zero(bytearray(original), offset, length))
    assert len(cases) == 40
    return cases


def set_at(original: bytes, offset: int, value: int) -> bytes:
    data = bytearray(original)
    data[offset : offset + 8] = struct.pack('<Q', value)
    return bytes(data)


@pytest.fixture(scope='module')
def corpus(tmp_path_factory) -> tuple[Path, list[tuple[str, Path]]]:
    folder = tmp_path_factory.mktemp('fuzz')
    original = write_flight_bag(folder / 'original.mcap')
    copies = []
    for i, (name, data) in enumerate(damaged_copies(original.read_bytes())):
        path = folder / f'case_{i:02d}.mcap'
        path.write_bytes(data)
        copies.append((name, path))
    return original, copies


def message_keys(bag) -> list[tuple[str, int, bytes]]:
    return [(m.topic, m.log_time, m.data) for m in bag.messages]


def check_read(name: str, path: Path, original) -> str:
    """One damaged copy through the reader and the analysis; what happened."""
    try:
        bag = read_bag(path)
    except BagError as err:
        text = str(err)
        assert '\n' not in text and text.startswith(str(path)), (name, text)
        return 'refused'
    expected = message_keys(original)
    read = message_keys(bag)
    if bag.complete:
        assert read == expected, f'{name}: complete but not the original messages'
        assert bag.counts() == original.counts(), name
    else:
        assert bag.problem and '\n' not in bag.problem, name
        assert not Counter(read) - Counter(expected), f'{name}: a message not in the original'
        if bag.lost is not None:
            counts = bag.counts()
            for topic, n in original.counts().items():
                assert counts.get(topic, 0) + bag.lost.get(topic, 0) == n, (name, topic)
    try:
        metrics, _, _ = analyze_bag(path)
    except (BagError, AnalysisError) as err:
        assert '\n' not in str(err), (name, str(err))
        return 'analysis refused'
    assert metrics['bag']['complete'] is bag.complete, name
    if not bag.complete:
        assert metrics['bag']['problem'] == bag.problem, name
    return 'complete' if bag.complete else 'incomplete'


def test_forty_damaged_bags_are_read_as_damaged_or_refused(corpus):
    original_path, copies = corpus
    original = read_bag(original_path)
    assert original.complete and original.statistics.chunk_count >= 20
    outcomes = {name: check_read(name, path, original) for name, path in copies}
    # A bag changed anywhere is never taken for complete: every byte is under a CRC.
    assert 'complete' not in outcomes.values(), outcomes
    described = [n for n, o in outcomes.items() if o in ('incomplete', 'analysis refused')]
    assert len(described) >= 30, outcomes  # most are read in part, not refused whole


def test_damage_is_located_and_counted(corpus):
    original_path, copies = corpus
    original = read_bag(original_path)
    by_name = dict(copies)
    chunk = next(n for n in by_name if n.startswith('bit flip in the data of the chunk'))
    bag = read_bag(by_name[chunk])
    (entry,) = bag.damage
    assert entry.what == 'chunk' and str(entry.offset) in chunk
    assert entry.chunk is not None and entry.lost
    assert sum(entry.lost.values()) == bag.messages_lost > 0
    assert f'chunk {entry.chunk} at offset {entry.offset}' in bag.problem
    assert len(bag.messages) == len(original.messages) - bag.messages_lost
    huge = read_bag(by_name['huge length of a chunk'])
    assert 'damaged length' in huge.problem and huge.messages_lost > 0
    assert len(huge.messages) + huge.messages_lost == len(original.messages)
    cut = read_bag(by_name['cut inside the 11th chunk'])
    assert cut.truncated and cut.lost is None and 'cut short' in cut.problem
    assert 0 < len(cut.messages) < len(original.messages)


def run(command: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / command), *args], capture_output=True, text=True, timeout=120)


def test_the_commands_on_damaged_bags(corpus, tmp_path):
    _, copies = corpus
    by_name = dict(copies)
    picked = [
        'bit flip in the first chunk (the schemas)',
        'huge length of a chunk',
        'bit flip in the rosbag2 metadata',
        'cut in the header',
    ]
    for name in picked:
        result = run('apf_analyze', str(by_name[name]), '--json', '--plots', str(tmp_path / 'p'))
        assert 'Traceback' not in result.stderr, (name, result.stderr)
        if result.returncode == 0:
            report = json.loads(result.stdout)
            assert report['bag']['complete'] is False and report['bag']['problem'], name
            assert 'warning' in result.stderr
        else:
            assert result.returncode in (2, 3), (name, result.returncode)
            assert len(result.stderr.strip().splitlines()) >= 1, name
            assert result.stderr.strip().splitlines()[-1].startswith('apf_analyze: ')
    played = run('apf_play', str(by_name['huge length of a chunk']))
    assert played.returncode == 3, played.stderr
    (line,) = played.stderr.strip().splitlines()
    assert 'damaged, not played' in line and '--skip-damaged' in line


# -- hostile bags: bombs, lying sizes, foreign channels, spoofed odometry ------------------

MIB = 2**20


def flight_messages(path: Path) -> list[tuple[str, str, int, bytes, int]]:
    """The messages of a bag as (topic, type, log time, data, source 0)."""
    return [(m.topic, m.channel.type_name, m.log_time, m.data, 0) for m in read_bag(path).messages]


def edited_odometry(messages, edit) -> list:
    """``messages`` with each odometry replaced by ``edit(k, odometry)``'s list of
    (odometry, source) (k: the sample's index)."""
    out, k = [], 0
    for topic, type_name, log_time, data, source in messages:
        if topic != '/quad/odom':
            out.append((topic, type_name, log_time, data, source))
            continue
        for odom, new_source in edit(k, deserialize_message(data, Odometry)):
            out.append((topic, type_name, log_time, serialize_message(odom), new_source))
        k += 1
    return out


def moved(odom: Odometry, x: float, y: float) -> Odometry:
    copy = deserialize_message(serialize_message(odom), Odometry)
    copy.pose.pose.position.x, copy.pose.pose.position.y = x, y
    return copy


def bounded_read(path: Path, monkeypatch, limit: int = 4 * MIB):
    """The bag read with MAX_KEPT_BYTES = ``limit``, and the peak of Python's allocations."""
    monkeypatch.setattr(bag_reader, 'MAX_KEPT_BYTES', limit)
    tracemalloc.start()
    try:
        bag = read_bag(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return bag, peak


@pytest.mark.parametrize('compression', ['zstd', 'lz4'])
def test_a_decompression_bomb_is_cut_at_the_limit_in_bounded_memory(
    tmp_path, monkeypatch, compression
):
    """250 MB of tiny messages in one small chunk (its header true): read up to the limit,
    the chunk's CRC still checked, the cut said in one line."""
    path = hostile_bags.bomb(tmp_path / 'bomb.mcap', compression=compression)
    assert path.stat().st_size < 2 * MIB
    bag, peak = bounded_read(path, monkeypatch)
    assert peak < 24 * MIB, peak  # the limit, two pieces and the parser's buffer
    assert not bag.complete and bag.over_limit and not bag.damage
    assert 'more than the reader keeps in memory' in bag.problem and '\n' not in bag.problem
    assert 0 < len(bag.messages) <= 4 * MIB // bag_reader.MESSAGE_COST
    metrics, _, _ = analyze_bag(bag)
    assert metrics['bag']['over_limit'] == bag.over_limit
    assert metrics['reached_goal'] is None and metrics['flown_path_length_m'] is None


@pytest.mark.parametrize('compression', ['zstd', 'lz4'])
def test_a_chunk_that_expands_past_its_declared_size_is_damaged_not_decompressed(
    tmp_path, monkeypatch, compression
):
    records = hostile_bags.repeated(hostile_bags.message(1, 1, b'\0' * 8), 200 * MIB)
    lying = hostile_bags.chunk(records, compression, declared=MIB)
    path = tmp_path / 'lying.mcap'
    path.write_bytes(
        hostile_bags.mcap(
            hostile_bags.schema(1, 'nav_msgs/msg/Odometry'),
            hostile_bags.channel(1, 1, '/quad/odom'),
            lying,
        )
    )
    bag, peak = bounded_read(path, monkeypatch, limit=64 * MIB)
    assert peak < 24 * MIB, peak
    (damage,) = bag.damage
    assert damage.what == 'chunk' and f'more than the {MIB} bytes it declares' in damage.detail
    assert not bag.messages and not bag.complete


def test_huge_declared_lengths_cost_no_memory(tmp_path, monkeypatch):
    """A message record inside a chunk declaring 2**40 bytes, an attachment declaring 2**62,
    a chunk declaring 2**40 uncompressed: each damaged, none allocated."""
    schema = hostile_bags.schema(1, 'nav_msgs/msg/Odometry')
    channel = hostile_bags.channel(1, 1, '/quad/odom')
    huge_message = bytes([hostile_bags.MESSAGE]) + struct.pack('<Q', 2**40) + b'\0' * 22
    cases = {
        'message': hostile_bags.mcap(schema, channel, hostile_bags.chunk([huge_message])),
        'attachment': hostile_bags.mcap(schema, channel, hostile_bags.attachment(2**62, b'x')),
        'chunk size': hostile_bags.mcap(
            schema, channel, hostile_bags.chunk([hostile_bags.message(1, 1)], declared=2**40)
        ),
    }
    for name, data in cases.items():
        path = tmp_path / f'{name}.mcap'
        path.write_bytes(data)
        bag, peak = bounded_read(path, monkeypatch)
        assert peak < 8 * MIB, (name, peak)
        assert bag.damage and not bag.complete, name
        assert '\n' not in bag.problem, name


def test_a_large_attachment_is_skipped_without_reading_it_into_memory(tmp_path, monkeypatch):
    """32 MB of attachment beside one message: the file is mapped, never copied."""
    size = 32 * MIB
    path = tmp_path / 'attachment.mcap'
    path.write_bytes(
        hostile_bags.mcap(
            hostile_bags.schema(1, 'std_msgs/msg/String'),
            hostile_bags.channel(1, 1, '/chatter'),
            hostile_bags.attachment(size, bytes(size)),
            hostile_bags.chunk([hostile_bags.message(1, 5, b'\0\x01\0\0\x01\0\0\0\0\0\0\0')]),
        )
    )
    bag, peak = bounded_read(path, monkeypatch)
    assert peak < 4 * MIB, peak
    assert bag.complete and len(bag.messages) == 1


def test_empty_records_in_a_chunk_make_it_damaged_at_once(tmp_path, monkeypatch):
    """250 MB of empty private records (9 bytes each) in one chunk: a chunk holds only
    schemas, channels and messages, so it is damaged at its first, not parsed for minutes."""
    records = hostile_bags.repeated(bytes([0x80]) + struct.pack('<Q', 0), 250 * MIB)
    path = tmp_path / 'empty_records.mcap'
    path.write_bytes(hostile_bags.mcap(hostile_bags.chunk(records)))
    bag, peak = bounded_read(path, monkeypatch)
    assert peak < 24 * MIB
    (damage,) = bag.damage
    assert 'inside it' in damage.detail and not bag.messages


def test_a_bomb_cut_short_is_read_as_cut(tmp_path, monkeypatch):
    data = hostile_bags.bomb(tmp_path / 'bomb.mcap').read_bytes()
    path = tmp_path / 'cut.mcap'
    path.write_bytes(data[: len(data) // 2])
    bag, peak = bounded_read(path, monkeypatch)
    assert peak < 8 * MIB and not bag.complete and bag.truncated
    assert '\n' not in bag.problem


def in_one_gib(*args: str) -> subprocess.CompletedProcess:
    """A command run with its address space limited to 1 GiB."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30))

    return subprocess.run(
        [str(BIN / args[0]), *args[1:]],
        capture_output=True,
        text=True,
        timeout=600,
        preexec_fn=limit,
    )


def test_the_bomb_through_apf_analyze_in_one_gib(tmp_path):
    """The tester's bomb (a 24 kB file of one zstd chunk of 250 MB of tiny odometry
    records) through the command with its address space limited to 1 GiB: one warning
    line, a report that says the bag was cut, exit 0; never a MemoryError."""
    path = hostile_bags.bomb(tmp_path / 'bomb.mcap')
    result = in_one_gib('apf_analyze', str(path), '--json')
    assert result.returncode == 0, result.stderr[-2000:]
    assert 'Traceback' not in result.stderr and 'MemoryError' not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith('apf_analyze: warning: ') and 'keeps in memory' in line
    report = json.loads(result.stdout)
    assert report['bag']['complete'] is False and report['bag']['over_limit']
    assert report['reached_goal'] is None


def test_a_bomb_of_whole_odometry_messages_in_one_gib_ends_in_one_line(tmp_path):
    """1.5 GB of valid odometry in six chunks of a 145 kB file: under the reader's limit of
    1 GiB kept the command needs more than the 1 GiB it is given, and says so in one line
    (exit 2), or analyses what it read; never a traceback."""
    odom = hostile_bags.message(1, 1, serialize_message(Odometry()))
    chunks = [hostile_bags.chunk(hostile_bags.repeated(odom, 250 * MIB)) for _ in range(6)]
    path = tmp_path / 'odometry_bomb.mcap'
    path.write_bytes(
        hostile_bags.mcap(
            hostile_bags.schema(1, 'nav_msgs/msg/Odometry'),
            hostile_bags.channel(1, 1, '/quad/odom'),
            *chunks,
        )
    )
    result = in_one_gib('apf_analyze', str(path))
    assert 'Traceback' not in result.stderr and 'MemoryError' not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert result.returncode in (0, 2), line
    assert line.startswith('apf_analyze: ')
    assert ('memory' in line) and ('warning' in line) == (result.returncode == 0)


def odometry_report(path: Path) -> dict:
    metrics, _, _ = analyze_bag(path)
    return metrics


def test_an_odometry_channel_of_another_type_is_reported_not_measured(corpus, tmp_path):
    original, _ = corpus
    messages = [
        (t, 'std_msgs/msg/String', log, serialize_message(String(data='x')), s)
        if t == '/quad/odom'
        else (t, ty, log, d, s)
        for t, ty, log, d, s in flight_messages(original)
    ]
    path = hostile_bags.write_messages(tmp_path / 'wrong_type.mcap', messages)
    metrics = odometry_report(path)
    assert 'std_msgs/msg/String' in metrics['odometry_problem']
    assert metrics['flown_path_length_m'] is None and metrics['reached_goal'] is None
    assert 'std_msgs/msg/String' in metrics['missing']['flown_path_length_m']
    (line,) = [w for w in metrics['warnings'] if 'not decoded, not measured' in w]
    assert line.startswith('/quad/odom: ')
    result = run('apf_analyze', str(path))
    assert result.returncode == 0 and 'Traceback' not in result.stderr
    assert 'warning: /quad/odom: ' in result.stdout


def test_a_wrong_type_beside_the_right_one_is_left_out(corpus, tmp_path):
    """A String channel on /quad/odom beside the Odometry one: reported, and the flight is
    measured from the odometry."""
    original, _ = corpus
    messages = flight_messages(original)
    messages.append(('/quad/odom', 'std_msgs/msg/String', 10, serialize_message(String()), 1))
    metrics = odometry_report(hostile_bags.write_messages(tmp_path / 'beside.mcap', messages))
    assert metrics['odometry_problem'] is None and metrics['reached_goal'] is True
    assert any('std_msgs/msg/String' in w for w in metrics['warnings'])


def test_a_truth_of_another_type_is_reported_and_the_odometry_measured(corpus, tmp_path):
    """A String channel on /quad/odom_truth (a peer's, or a damaged bag): said, and the
    flight is measured on /quad/odom, as a bag without the truth."""
    original, _ = corpus
    messages = flight_messages(original)
    messages.append(
        ('/quad/odom_truth', 'std_msgs/msg/String', 10, serialize_message(String()), 1)
    )
    metrics = odometry_report(hostile_bags.write_messages(tmp_path / 'truth.mcap', messages))
    assert metrics['state_source'] == 'quad/odom' and metrics['reached_goal'] is True
    assert metrics['odometry_problem'] is None
    (line,) = [w for w in metrics['warnings'] if 'measured on quad/odom instead' in w]
    assert line.startswith('/quad/odom_truth is recorded as std_msgs/msg/String')


def test_nan_and_infinite_odometry_samples_are_left_out(corpus, tmp_path):
    original, _ = corpus
    good = odometry_report(original)

    def poison(k: int, odom: Odometry):
        if k % 10 == 5:
            odom.pose.pose.position.x = math.nan if k % 20 == 5 else math.inf
        if k == 17:
            odom.twist.twist.linear.y = 1e308  # finite, its speed is not
            odom.twist.twist.linear.x = 1e308
        return [(odom, 0)]

    path = hostile_bags.write_messages(
        tmp_path / 'nan.mcap', edited_odometry(flight_messages(original), poison)
    )
    metrics = odometry_report(path)
    assert any('NaN or infinite values: left out' in w for w in metrics['warnings'])
    assert math.isfinite(metrics['flown_path_length_m'])
    assert metrics['flown_path_length_m'] == pytest.approx(good['flown_path_length_m'], abs=0.01)
    assert metrics['reached_goal'] is True


def test_all_nan_odometry_gives_no_verdict(corpus, tmp_path):
    original, _ = corpus

    def poison(k: int, odom: Odometry):
        odom.pose.pose.position.x = math.nan
        return [(odom, 0)]

    path = hostile_bags.write_messages(
        tmp_path / 'all_nan.mcap', edited_odometry(flight_messages(original), poison)
    )
    metrics = odometry_report(path)
    assert metrics['reached_goal'] is None and metrics['flown_path_length_m'] is None
    assert metrics['final_goal_error_m'] is None


def test_odometry_near_the_float_limit_gives_no_infinite_path(corpus, tmp_path):
    original, _ = corpus

    def huge(k: int, odom: Odometry):
        return [(moved(odom, 1.7e308 * (-1) ** k, 1.0), 0)]

    path = hostile_bags.write_messages(
        tmp_path / 'huge.mcap', edited_odometry(flight_messages(original), huge)
    )
    metrics = odometry_report(path)
    assert metrics['flown_path_length_m'] is None
    assert 'faster than 100 m/s' in metrics['missing']['flown_path_length_m']
    assert metrics['reached_goal'] is None


@pytest.mark.parametrize(
    'how',
    [
        'two channels',
        'interleaved, same stamps',
        'interleaved, stamps behind',
        'interleaved, stamps between',
    ],
)
def test_two_odometry_sources_are_reported_not_measured_as_one_path(corpus, tmp_path, how):
    """A spoofer on /quad/odom (its own channel, or interleaved on the recorded one with
    the vehicle's stamps or older ones): no path of 1000 m, no verdict from it, a warning."""
    original, _ = corpus

    def spoof(k: int, odom: Odometry):
        fake = moved(odom, 40.0, -30.0)
        if how == 'interleaved, stamps behind':
            fake.header.stamp.sec = max(0, fake.header.stamp.sec - 1)
        if how == 'interleaved, stamps between':  # 1 ms after the vehicle's: always later
            fake.header.stamp.nanosec += 1_000_000
        return [(odom, 0), (fake, 1 if how == 'two channels' else 0)]

    path = hostile_bags.write_messages(
        tmp_path / 'spoofed.mcap', edited_odometry(flight_messages(original), spoof)
    )
    metrics = odometry_report(path)
    assert metrics['odometry_problem'] and 'odometry sources' in metrics['odometry_problem']
    assert metrics['flown_path_length_m'] is None and metrics['reached_goal'] is None
    assert metrics['odometry_problem'] in metrics['warnings']
    assert 'odometry sources' in metrics['missing']['flown_path_length_m']


def test_a_clock_going_back_is_flagged(corpus, tmp_path):
    original, _ = corpus
    messages = []
    for topic, type_name, log, data, source in flight_messages(original):
        messages.append((topic, type_name, log, data, source))
        if topic == '/clock' and log > 10**9:
            back = serialize_message(Clock(clock=Time(sec=0, nanosec=5)))
            messages.append((topic, type_name, log, back, source))
    metrics = odometry_report(hostile_bags.write_messages(tmp_path / 'clock.mcap', messages))
    assert metrics['clock_problem'] and 'goes back' in metrics['clock_problem']
    assert metrics['clock_problem'] in metrics['warnings']
    assert metrics['reached_goal'] is True  # the odometry itself is one stream


# Nine levels of nine aliases: 9**9 strings when expanded.
ALIAS_BOMB = 'a: &a [x, x, x, x, x, x, x, x, x]\n' + ''.join(
    f'{c}: &{c} [{", ".join(["*" + p] * 9)}]\n'
    for p, c in zip('abcdefgh', 'bcdefghi', strict=True)
)


@pytest.mark.parametrize(
    'document',
    [
        '[' * 100_000 + ']' * 100_000,
        ALIAS_BOMB,
    ],
    ids=['nested 100000 deep', 'alias bomb'],
)
def test_a_hostile_rosbag2_metadata_record_is_not_used(tmp_path, document):
    """The metadata record's YAML (what gives the counts when there is no summary) read
    within the safe loader's bounds: not used, never a RecursionError."""
    entry = hostile_bags.string('serialized_metadata') + hostile_bags.string(document)
    body = hostile_bags.string('rosbag2') + struct.pack('<I', len(entry)) + entry
    odom = serialize_message(Odometry())
    path = tmp_path / 'metadata.mcap'
    path.write_bytes(
        hostile_bags.mcap(
            hostile_bags.schema(1, 'nav_msgs/msg/Odometry'),
            hostile_bags.channel(1, 1, '/quad/odom'),
            hostile_bags.chunk([hostile_bags.message(1, 1, odom)]),
            hostile_bags.record(METADATA, body),
        )
    )
    bag = read_bag(path)
    assert bag.metadata is None and len(bag.messages) == 1
    result = run('apf_analyze', str(path))
    assert result.returncode == 0 and 'Traceback' not in result.stderr, result.stderr[-2000:]


def test_play_leaves_out_a_second_channel_of_another_type(corpus, tmp_path):
    """A String channel on /quad/odom beside the Odometry one: its bytes would go out as
    Odometry; apf_play leaves them out with one line."""
    from apf_bag.play_cli import playable

    original, _ = corpus
    messages = flight_messages(original)
    messages.append(('/quad/odom', 'std_msgs/msg/String', 10, serialize_message(String()), 1))
    bag = read_bag(hostile_bags.write_messages(tmp_path / 'second.mcap', messages))
    played, lines = playable(bag, dict(bag.channels))
    assert len(played) == len(messages) - 1
    assert all(m.channel.type_name == bag.channels[m.topic].type_name for m in played)
    (line,) = lines
    assert line.startswith('/quad/odom: 1 message(s) of a second channel') and 'not played' in line
