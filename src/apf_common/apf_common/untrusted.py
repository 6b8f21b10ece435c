"""Text and files from users and peers, as the tools show and open them.

One rule for every package: which characters never reach a terminal, a file name or a
process argument raw (:data:`CONTROL`), how such text is shown (:func:`printable`) and
named in a refusal (:func:`control_character`), which files are never opened for
reading (:func:`file_kind`: a FIFO would block, a device such as ``/dev/zero`` never ends),
and how reports holding values measured on hostile input stay valid JSON
(:func:`json_text`).
"""

from __future__ import annotations

import json
import math
import re
import stat
from typing import Any

# Characters that move the cursor, clear the screen, end a line or reorder or hide what
# follows: C0 (NUL, ESC, newline ...), DEL, C1, the zero-width and line/paragraph
# separators, the bidirectional overrides and isolates, and the byte-order mark.
CONTROL = re.compile('[\x00-\x1f\x7f-\x9f\u200b-\u200f\u2028-\u202e\u2060-\u206f\ufeff]')

_KINDS = (
    (stat.S_ISDIR, 'a directory'),
    (stat.S_ISFIFO, 'a FIFO'),
    (stat.S_ISCHR, 'a character device'),
    (stat.S_ISBLK, 'a block device'),
    (stat.S_ISSOCK, 'a socket'),
)


def _escaped(match: re.Match) -> str:
    code = ord(match.group())
    return f'\\x{code:02x}' if code < 0x100 else f'\\u{code:04x}'


def printable(text: str, newlines: bool = False) -> str:
    """``text`` with every :data:`CONTROL` character escaped (``\\x1b``, ``\\u202e``), so
    it shows as one line and cannot drive the terminal; with ``newlines``, line breaks are
    kept (a note of several lines)."""
    text = str(text)
    if newlines:
        return '\n'.join(printable(line) for line in text.split('\n'))
    return CONTROL.sub(_escaped, text)


def control_character(text: str) -> str | None:
    """The first :data:`CONTROL` character of ``text`` and where it is, as ``U+001B at 3``
    (for a refusal); None when it has none."""
    found = CONTROL.search(text)
    return None if found is None else f'U+{ord(found.group()):04X} at {found.start()}'


def file_kind(mode: int) -> str | None:
    """What a file of ``mode`` (``os.stat(...).st_mode``) is when it is not a regular
    file, e.g. ``a FIFO``; None for a regular file, the only kind the tools read."""
    if stat.S_ISREG(mode):
        return None
    return next((kind for test, kind in _KINDS if test(mode)), 'not a regular file')


def finite_json(value: Any) -> Any:
    """``value`` (dicts, lists, tuples, numbers, strings) with every NaN and infinity
    replaced by None: JSON has no such numbers (``json.dumps`` would write ``NaN``)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_json(v) for v in value]
    return value


def json_text(value: Any, indent: int | None = None) -> str:
    """``value`` as strict JSON, NaN and infinities as null (:func:`finite_json`)."""
    return json.dumps(finite_json(value), indent=indent, allow_nan=False)
