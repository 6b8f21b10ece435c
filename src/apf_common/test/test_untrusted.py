"""The one rule for untrusted text and files: shown escaped, named in refusals, never
opened unless regular; reports of hostile values stay strict JSON."""

from __future__ import annotations

import json
import os
import socket
import stat

import pytest

from apf_common.untrusted import (
    CONTROL,
    control_character,
    file_kind,
    finite_json,
    json_text,
    printable,
)

HOSTILE = {
    'NUL': '\x00',
    'ESC clear screen': '\x1b[2J',
    'newline': '\n',
    'carriage return': '\r',
    'DEL': '\x7f',
    'C1 CSI': '\x9b',
    'bidi override': '\u202e',
    'bidi isolate': '\u2066',
    'zero width space': '\u200b',
    'line separator': '\u2028',
    'byte order mark': '\ufeff',
}


@pytest.mark.parametrize('name', sorted(HOSTILE))
def test_every_hostile_character_is_escaped_and_named(name):
    text = 'bag' + HOSTILE[name] + 'name'
    shown = printable(text)
    assert not CONTROL.search(shown) and shown.isprintable(), repr(shown)
    assert shown.startswith('bag') and shown.endswith('name')
    assert control_character(text) == f'U+{ord(HOSTILE[name][0]):04X} at 3'


def test_plain_text_is_unchanged_and_has_no_control_character():
    for text in ('uav1/quad/odom', 'Straße é 東京', 'a b\tc'.replace('\t', ' ')):
        assert printable(text) == text
        assert control_character(text) is None


def test_newlines_kept_on_request_only():
    assert printable('a\nb\x1b', newlines=True) == 'a\nb\\x1b'
    assert printable('a\nb') == 'a\\x0ab'


def test_file_kinds(tmp_path):
    regular = tmp_path / 'f'
    regular.write_bytes(b'x')
    fifo = tmp_path / 'p'
    os.mkfifo(fifo)
    sock_path = tmp_path / 's'
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(sock_path))
        kinds = {
            regular: None,
            tmp_path: 'a directory',
            fifo: 'a FIFO',
            sock_path: 'a socket',
        }
        for path, kind in kinds.items():
            assert file_kind(os.stat(path).st_mode) == kind, path
    finally:
        sock.close()
    assert file_kind(os.stat('/dev/zero').st_mode) == 'a character device'
    assert file_kind(stat.S_IFBLK) == 'a block device'


def test_non_finite_numbers_become_null_and_the_text_is_strict_json():
    value = {'a': float('nan'), 'b': [1.0, float('inf'), (float('-inf'), 2)], 'c': 'x'}
    assert finite_json(value) == {'a': None, 'b': [1.0, None, [None, 2]], 'c': 'x'}
    text = json_text(value, indent=2)
    assert 'NaN' not in text and 'Infinity' not in text
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c))['b'][1] is None
