"""The bounded YAML loader: what it refuses, in one line, and what it reads as YAML 1.2."""

import os

import pytest

from apf_common.safe_yaml import (
    MAX_ALIASES,
    MAX_DEPTH,
    YamlError,
    compose_yaml,
    excerpt,
    load_yaml,
)


def test_it_reads_ordinary_documents_and_yaml_12_floats():
    assert load_yaml(b'a: [1.0e9, 1e-7, 2, .5]\nb: {c: x}\n') == {
        'a': [1e9, 1e-7, 2, 0.5],
        'b': {'c': 'x'},
    }


@pytest.mark.parametrize(
    ('text', 'reason'),
    [
        (b'a: 1\na: 2\n', "duplicate key 'a' (line 2)"),
        (b'a: \xff', 'not UTF-8'),
        ('a: [' + '[' * MAX_DEPTH + ']' * MAX_DEPTH + ']', f'more than {MAX_DEPTH} levels'),
        ('a: &x 1\nb: [' + ', '.join(['*x'] * (MAX_ALIASES + 1)) + ']', 'aliases'),
        ('a: ' + '1' * 5000, 'cannot convert'),
        ('a: !!python/name:os.system', 'not valid YAML'),
        ('a: \x00', 'NUL'),
        ('a: 1\n# \x1b[2J\n', 'unacceptable character #x001b'),  # a raw control character
        ('a: b\x07', 'unacceptable character #x0007'),
        (b'x' * 1_000_001, 'larger than'),
    ],
)
def test_it_refuses_in_one_line(text, reason):
    with pytest.raises(YamlError) as err:
        load_yaml(text)
    message = str(err.value)
    assert reason in message and '\n' not in message and len(message) < 300


@pytest.mark.parametrize('text', ['a: 1\n# \x1b[2J\n', 'a: b\x07', 'gust\x1b[2J'])
def test_a_raw_control_character_is_refused_in_one_line_by_both_readers(text):
    # PyYAML checks the characters as its loader is made, before any document is read.
    for read in (load_yaml, compose_yaml):
        with pytest.raises(YamlError) as err:
            read(text)
        message = str(err.value)
        assert 'unacceptable character' in message and '\n' not in message


def test_an_excerpt_is_short_and_never_built_whole():
    huge = [list(range(1000))] * 1000  # a million elements by reference, as an alias bomb
    assert len(excerpt(huge)) <= 40 and len(excerpt('x' * 10**6)) <= 40


def test_a_file_is_read_only_when_regular_and_small(tmp_path):
    from apf_common.safe_yaml import MAX_BYTES, read_file

    small = tmp_path / 'small.yaml'
    small.write_bytes(b'a: 1\n')
    assert read_file(small) == b'a: 1\n'
    big = tmp_path / 'big.yaml'
    big.write_bytes(b'#' * (MAX_BYTES + 1))
    fifo = tmp_path / 'fifo'
    os.mkfifo(fifo)  # no writer: opening it must not wait for one
    for path, reason in ((big, 'larger than'), ('/dev/zero', 'not a regular'), (fifo, 'regular')):
        with pytest.raises(YamlError, match=reason):
            read_file(path)
    with pytest.raises(OSError):
        read_file(tmp_path / 'missing.yaml')
