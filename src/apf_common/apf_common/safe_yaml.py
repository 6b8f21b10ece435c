"""YAML for files a user (or anyone) hands in: bounded before anything is built from it.

PyYAML's ``safe_load`` builds no Python objects of its own choosing, but it does take any
amount of memory and recursion a file asks for: an alias bomb (a few lines whose anchors
expand to gigabytes), a deeply nested document (a RecursionError), a number of thousands
of digits (a ValueError from ``int``), and it keeps the last of two equal keys without a
word. :func:`load_yaml` refuses each with one line, :class:`YamlError`, before the
document is built.
"""

from __future__ import annotations

import contextlib
import os
import re
import reprlib
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from yaml.events import AliasEvent, MappingStartEvent, SequenceStartEvent
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

MAX_BYTES = 1_000_000  # a scenario is a few kB; 1 MB leaves room for generated ones
MAX_DEPTH = 32  # nesting of mappings and lists
MAX_ALIASES = 64  # uses of anchors (an alias bomb needs thousands)
MAX_NODES = 200_000  # scalars, lists and mappings in the whole document
MAX_SCALAR_CHARS = 10_000  # one value's text
EXCERPT = 40  # characters of a value quoted in an error message


class YamlError(ValueError):
    """The text is not a YAML document this project reads; the message says why."""


_SHORT = reprlib.Repr()  # (keyword arguments only from Python 3.12)
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxtuple, _SHORT.maxdict = 2, 4, 4, 4
_SHORT.maxstring = _SHORT.maxother = _SHORT.maxlong = EXCERPT


def excerpt(value: Any, limit: int = EXCERPT) -> str:
    """A short ``repr`` of ``value`` for an error message: never more than ``limit``
    characters, and never built in full (an alias bomb's repr would not fit in memory)."""
    text = _SHORT.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + '...'


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader with a budget: depth, aliases, nodes, scalar size; no duplicate keys."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        if self.check_event(AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise YamlError(f'more than {MAX_ALIASES} aliases (*name): refused')
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise YamlError(f'more than {MAX_NODES} values: refused')
        nested = self.check_event(MappingStartEvent, SequenceStartEvent)
        if nested:
            self._depth += 1
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlError(f'nested more than {MAX_DEPTH} levels deep (line {mark.line + 1})')
        try:
            return super().compose_node(parent, index)
        finally:
            if nested:
                self._depth -= 1

    def construct_scalar(self, node):
        if len(node.value) > MAX_SCALAR_CHARS:
            raise YamlError(
                f'a value of {len(node.value)} characters (line {node.start_mark.line + 1}): '
                f'more than {MAX_SCALAR_CHARS}'
            )
        return super().construct_scalar(node)

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: SafeLoader refuses it below
                duplicate = False
            if duplicate:
                raise YamlError(
                    f'duplicate key {excerpt(key)} (line {key_node.start_mark.line + 1})'
                )
            with contextlib.suppress(TypeError):
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 (PyYAML) reads 1.0e9 and 1e-7 as strings: it wants a sign in the exponent and
# a dot in the mantissa. Read them as YAML 1.2 does, as numbers, so a user's value is not
# refused as "not a number".
_BoundedLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$'),
    list('-+0123456789.'),
)


def read_file(path: str | Path) -> bytes:
    """The bytes of the regular file ``path``, at most :data:`MAX_BYTES` of them: a larger
    file, a device (``/dev/zero`` never ends) or a pipe is refused with
    :class:`YamlError`; an unreadable one raises ``OSError``."""
    # Non-blocking, so that opening a pipe with no writer does not wait for one.
    with os.fdopen(os.open(path, os.O_RDONLY | os.O_NONBLOCK), 'rb') as f:
        info = os.fstat(f.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise YamlError('not a regular file')
        if info.st_size > MAX_BYTES:
            raise YamlError(f'{info.st_size} bytes: larger than {MAX_BYTES} bytes')
        data = f.read(MAX_BYTES + 1)
    if len(data) > MAX_BYTES:  # it grew while being read
        raise YamlError(f'more than {MAX_BYTES} bytes')
    return data


def load_yaml(data: bytes | str) -> Any:
    """The document in ``data`` (bytes: strict UTF-8), within the budget above; raises
    :class:`YamlError` with one line saying what is wrong."""
    loader = _guarded(lambda: _BoundedLoader(_text(data)))  # PyYAML checks characters here
    try:
        return _guarded(loader.get_single_data)
    finally:
        loader.dispose()


def compose_yaml(data: bytes | str) -> Node | None:
    """The node tree of the document in ``data`` (None for an empty one), within the same
    budget as :func:`load_yaml`, for a reader that needs what the values are written as
    (plain or quoted) rather than what PyYAML makes of them. An alias is refused (each
    node of the tree appears once), as are duplicate keys and oversized values."""
    loader = _guarded(lambda: _BoundedLoader(_text(data)))
    try:
        root = _guarded(loader.get_single_node)
    finally:
        loader.dispose()
    if root is not None:
        _check_tree(root)
    return root


def read_yaml_file(
    path: str | Path,
    shown: str,
    error: type[Exception],
    parse: Callable[[bytes | str], Any] = load_yaml,
) -> Any:
    """``parse`` (:func:`load_yaml` or :func:`compose_yaml`) of the file ``path``; anything
    wrong, unreadable or refused, raises ``error`` with one line that starts with
    ``shown`` (how the caller names the file)."""
    try:
        return parse(read_file(path))
    except OSError as err:
        raise error(f'{shown}: cannot read: {err.strerror or err}') from None
    except YamlError as err:
        raise error(f'{shown}: {err}') from None


def _text(data: bytes | str) -> str:
    if len(data) > MAX_BYTES:
        raise YamlError(f'{len(data)} bytes: larger than {MAX_BYTES} bytes')
    if isinstance(data, bytes):
        try:
            data = data.decode('utf-8')
        except UnicodeDecodeError as err:
            bad = excerpt(data[err.start : err.start + 4])
            raise YamlError(f'not UTF-8 text (byte {err.start}: {bad})') from None
    if '\x00' in data:
        raise YamlError('not text: it has a NUL character')
    return data


def _guarded(read: Callable[[], Any]) -> Any:
    """``read()``, with every failure of PyYAML turned into one :class:`YamlError` line."""
    try:
        return read()
    except YamlError:
        raise
    except yaml.YAMLError as err:
        raise YamlError(f'not valid YAML: {_one_line(err)}') from None
    except ValueError as err:  # e.g. an integer of more than 4300 digits
        raise YamlError(f'a value YAML cannot convert: {_one_line(err)}') from None
    except RecursionError:
        raise YamlError(f'nested too deeply (more than {MAX_DEPTH} levels)') from None


def _check_tree(root: Node) -> None:
    """What :class:`_BoundedLoader` checks while it constructs, on a composed tree."""
    seen: set[int] = set()
    pending = [root]
    while pending:
        node = pending.pop()
        if id(node) in seen:
            raise YamlError(f'an alias (*name) at line {node.start_mark.line + 1}: refused')
        seen.add(id(node))
        if isinstance(node, ScalarNode):
            if len(node.value) > MAX_SCALAR_CHARS:
                raise YamlError(
                    f'a value of {len(node.value)} characters (line {node.start_mark.line + 1})'
                    f': more than {MAX_SCALAR_CHARS}'
                )
        elif isinstance(node, SequenceNode):
            pending.extend(node.value)
        elif isinstance(node, MappingNode):
            keys: set[str] = set()
            for key, value in node.value:
                if isinstance(key, ScalarNode):
                    if key.value in keys:
                        raise YamlError(
                            f'duplicate key {excerpt(key.value)} (line {key.start_mark.line + 1})'
                        )
                    keys.add(key.value)
                pending.extend((key, value))


def _one_line(err: Exception) -> str:
    text = ' '.join(str(err).split())
    return text if len(text) <= 200 else text[:197] + '...'
