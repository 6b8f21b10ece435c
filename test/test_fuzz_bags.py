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
import random
import struct
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from flight_bag import write_flight_bag

from apf_analysis.analyze import AnalysisError, analyze_bag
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
        offset = chunk[0] + records_at + rng.randrange(chunk[2] - (records_at - 9))
        add(f'bit flip in the data of the chunk at {chunk[0]}', flip(bytearray(original), offset))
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
