"""A node's command line read as rcl reads it, so that it can be checked before rcl does.

rcl refuses a malformed ``--ros-args`` section with a log line and an exception, and it
keeps a parameter the node never declares without a word (the node runs with its
default). :func:`parse_node_arguments` reads the same grammar in plain Python and raises
one :class:`RosArgsError` line naming what is wrong; :meth:`NodeArguments.overrides`
gives the parameters that apply to one node, from ``-p`` and from the sections of the
parameter files that match its name and namespace, typed as rcl types them, so that
:func:`apf_common.params.check_overrides` can refuse unknown names and bad values before
the node starts.

What rcl accepts, as this module reads it (and ``test_ros_args.py`` checks against
rclpy's own reading):

- ``--ros-args`` opens a section and ``--`` closes it; outside, the arguments are the
  program's own;
- ``-p``/``--param [NODE:]NAME:=VALUE``, VALUE a YAML scalar or a list of scalars of one
  type; without ``NODE:`` it applies to every node;
- ``--params-file FILE``: a mapping of node sections (``/ns/node``, nested keys, or
  wildcards: ``*`` one token, ``**`` any number, ``/**`` every node) holding
  ``ros__parameters``, whose nested mappings are dotted parameter names; a section
  whose key ends in a wildcard is shared by the nodes it matches;
- ``-r``/``--remap [NODE:]FROM:=TO``, ``__ns``/``__node`` (``__name``) among them; the
  first rule that matches wins;
- ``--log-level [LOGGER:=]LEVEL``, ``-e``/``--enclave /NAME``, ``--log-file-name NAME``,
  ``--enable-``/``--disable-`` ``rosout-logs``, ``stdout-logs``, ``external-lib-logs``.

Values are typed as rcl's YAML parser types them, not as PyYAML does: a quoted value is a
string; otherwise ``true``/``yes``/``on`` (and their capitalised forms) are booleans,
C integers (``017`` octal, ``0x1f`` hexadecimal) are integers, C doubles (``nan`` and
``inf`` among them) are doubles, and anything else is a string (``null`` too).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from apf_common.safe_yaml import YamlError, compose_yaml, excerpt, read_yaml_file

ROS_ARGS = '--ros-args'
END_OF_ROS_ARGS = '--'
PARAMETERS_KEY = 'ros__parameters'
EVERY_NODE = '/**'
LOG_LEVELS = ('unset', 'debug', 'info', 'warn', 'error', 'fatal')
SWITCHES = frozenset(
    f'--{state}-{what}'
    for state in ('enable', 'disable')
    for what in ('rosout-logs', 'stdout-logs', 'external-lib-logs')
)
INT64 = 2**63

_TOKEN = r'[A-Za-z_][A-Za-z0-9_]*'
_NAME = re.compile(rf'{_TOKEN}(?:\.{_TOKEN})*')  # a parameter name: dotted tokens
_NODE_NAME = re.compile(_TOKEN)
_NAMESPACE = re.compile(rf'/|(?:/{_TOKEN})+')
_SECTION_TOKEN = re.compile(rf'{_TOKEN}|\*\*?')
_TOPIC_TOKEN = r'(?:[A-Za-z_][A-Za-z0-9_]*|\{[A-Za-z_][A-Za-z0-9_]*\})+'
_TOPIC = re.compile(rf'(?:~/|/)?{_TOPIC_TOKEN}(?:/{_TOPIC_TOKEN})*|~')
_TRUE = ('y', 'Y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON')
_FALSE = ('n', 'N', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF')
_BOOLS = {**dict.fromkeys(_TRUE, True), **dict.fromkeys(_FALSE, False)}
_C_INT = re.compile(r'[+-]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_C_DOUBLE = re.compile(
    r'[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf|infinity|nan)', re.IGNORECASE
)
_YAML_SPECIAL = {
    **{
        f'{sign}.{inf}': value
        for inf in ('inf', 'Inf', 'INF')
        for sign, value in (('', math.inf), ('+', math.inf), ('-', -math.inf))
    },
    **dict.fromkeys(('.nan', '.NaN', '.NAN'), math.nan),
}


class RosArgsError(ValueError):
    """A command line rcl would refuse, or a parameter file it cannot read; the message
    says which argument and why, in one line."""


@dataclass(frozen=True)
class Override:
    """One parameter value given to a node: its name, its value as rcl types it, and
    where it was given (``-p NAME:=VALUE``, or a file and its section). ``shared``: it
    comes from a file section for every node that matches (a key ending in a wildcard,
    ``/**``), so a node that does not declare it leaves it to the others."""

    name: str
    value: Any
    source: str
    shared: bool = False


@dataclass(frozen=True)
class Section:
    """The parameters one section of a parameter file (or one ``-p``) gives: ``key`` is
    the node pattern it applies to (``/**`` for every node); ``shared``: a file section
    whose key ends in a wildcard, so it does not name one node (see :class:`Override`)."""

    key: str
    params: dict[str, Any]
    source: str
    shared: bool = False

    def applies_to(self, fully_qualified_name: str) -> bool:
        return section_pattern(self.key).fullmatch(fully_qualified_name) is not None


@dataclass(frozen=True)
class Remap:
    node: str | None  # the rule's NODE: prefix (the node's name before any remapping)
    source: str
    target: str


@dataclass
class NodeArguments:
    """A command line split into the program's own arguments and what its ROS arguments
    give: parameter sections (``-p`` and files, in order) and remapping rules."""

    own: list[str] = field(default_factory=list)
    # The nodes of a process that hosts several (apf_common.hosted_nodes); empty: one.
    hosted: list[Any] = field(default_factory=list)
    sections: list[Section] = field(default_factory=list)
    remaps: list[Remap] = field(default_factory=list)

    def identity(self, name: str, namespace: str = '/') -> tuple[str, str]:
        """The node's name and namespace after ``__node`` and ``__ns`` (first match)."""
        new_name = self._first_remap(name, ('__node', '__name'))
        new_namespace = self._first_remap(name, ('__ns',))
        return new_name or name, new_namespace or namespace

    def _first_remap(self, name: str, sources: tuple[str, ...]) -> str | None:
        for rule in self.remaps:
            if rule.source in sources and rule.node in (None, name):
                return rule.target
        return None

    def overrides(self, name: str, namespace: str = '/') -> Iterator[Override]:
        """Every parameter value this command line gives node ``name`` (its name before
        remapping), from every section that applies, in order."""
        name, namespace = self.identity(name, namespace)
        fqn = namespace.rstrip('/') + '/' + name
        for section in self.sections:
            if section.applies_to(fqn):
                for key, value in section.params.items():
                    yield Override(key, value, section.source, section.shared)


def parse_node_arguments(argv: Sequence[str]) -> NodeArguments:
    """Read ``argv`` (without the program name); raises :class:`RosArgsError`."""
    out = NodeArguments()
    args = list(argv)
    in_ros = False
    i = 0
    while i < len(args):
        arg = args[i]
        i += 1
        if not in_ros:
            if arg == ROS_ARGS:
                in_ros = True
            else:
                out.own.append(arg)
            continue
        if arg == END_OF_ROS_ARGS:
            in_ros = False
            continue
        if arg == ROS_ARGS or arg in SWITCHES:
            continue
        if arg not in _WITH_VALUE:
            raise RosArgsError(
                f'unknown ROS argument {excerpt(arg)} (after --ros-args: -p NAME:=VALUE, '
                '--params-file FILE, -r FROM:=TO, --log-level LEVEL)'
            )
        if i >= len(args):
            raise RosArgsError(f'{arg} needs {_WITH_VALUE[arg]} after it')
        value = args[i]
        i += 1
        if arg in ('-p', '--param'):
            out.sections.append(_param_rule(arg, value))
        elif arg == '--params-file':
            out.sections.extend(read_params_file(value))
        elif arg in ('-r', '--remap'):
            out.remaps.append(_remap_rule(arg, value))
        elif arg == '--log-level':
            level = value.rpartition(':=')[2]
            if level.lower() not in LOG_LEVELS:
                raise RosArgsError(
                    f'{arg} {excerpt(value)}: the level must be one of {", ".join(LOG_LEVELS)}'
                )
        elif arg in ('-e', '--enclave'):
            if not _NAMESPACE.fullmatch(value):
                raise RosArgsError(f'{arg} {excerpt(value)}: expected an absolute name, /NAME')
        elif arg == '--log-config-file':
            raise RosArgsError(
                f'{arg}: the logging backend of these ROS wheels takes no configuration file'
            )
        elif not value:  # --log-file-name
            raise RosArgsError(f'{arg} needs {_WITH_VALUE[arg]} after it')
    return out


_WITH_VALUE = {
    '-p': 'NAME:=VALUE',
    '--param': 'NAME:=VALUE',
    '--params-file': 'FILE',
    '-r': 'FROM:=TO',
    '--remap': 'FROM:=TO',
    '--log-level': 'LEVEL',
    '-e': 'an enclave name',
    '--enclave': 'an enclave name',
    '--log-config-file': 'FILE',
    '--log-file-name': 'NAME',
}


def _param_rule(flag: str, rule: str) -> Section:
    shown = f'{flag} {excerpt(rule, 60)}'
    target, sep, text = rule.partition(':=')
    node, colon, name = target.rpartition(':')
    if not sep:
        raise RosArgsError(f'{shown}: expected NAME:=VALUE')
    if colon and not _NODE_NAME.fullmatch(node):
        raise RosArgsError(f'{shown}: {excerpt(node)} is not a node name')
    if not _NAME.fullmatch(name):
        raise RosArgsError(
            f'{shown}: {excerpt(name)} is not a parameter name (letters, digits and _, '
            'dotted; not starting with a digit)'
        )
    if text == '':
        raise RosArgsError(f'{shown}: no value after :=')
    try:
        value = _value(compose_yaml(text), name, lines=False)
    except (YamlError, _FormatError) as err:
        raise RosArgsError(f'{shown}: {err}') from None
    return Section(node if colon else EVERY_NODE, {name: value}, shown)


def _remap_rule(flag: str, rule: str) -> Remap:
    shown = f'{flag} {excerpt(rule, 60)}'
    source, sep, target = rule.partition(':=')
    node, colon, rest = source.partition(':')
    if colon:
        source = rest
    if not sep or not source or not target:
        raise RosArgsError(f'{shown}: expected FROM:=TO')
    if colon and not _NODE_NAME.fullmatch(node):
        raise RosArgsError(f'{shown}: {excerpt(node)} is not a node name')
    if source == '__ns':
        if not _NAMESPACE.fullmatch(target):
            raise RosArgsError(
                f'{shown}: a namespace is absolute, /NAME[/NAME...], each name of letters, '
                'digits and _ not starting with a digit'
            )
    elif source in ('__node', '__name'):
        if not _NODE_NAME.fullmatch(target):
            raise RosArgsError(
                f'{shown}: a node name is letters, digits and _, not starting with a digit'
            )
    elif not (_TOPIC.fullmatch(source) and _TOPIC.fullmatch(target)):
        raise RosArgsError(f'{shown}: expected topic or service names, FROM:=TO')
    return Remap(node if colon else None, source, target)


def read_params_file(path: str) -> list[Section]:
    """The node sections of a ROS 2 parameter file; raises :class:`RosArgsError` naming
    the file (and the key) for anything rcl would refuse or misread."""
    shown = f'--params-file {path}'
    root = read_yaml_file(path, shown, RosArgsError, compose_yaml)
    if root is None:
        return []
    if not isinstance(root, MappingNode):
        raise RosArgsError(f'{shown}: expected a mapping of node names, line {_line(root)}')
    sections: list[Section] = []
    try:
        _node_sections(root, [], sections, path)
    except _FormatError as err:
        raise RosArgsError(f'{shown}: {err}') from None
    return sections


class _FormatError(ValueError):
    """What is wrong inside a value or a file; the caller names the argument."""


def _node_sections(node: MappingNode, parts: list[str], out: list[Section], path: str) -> None:
    """Walk the node-name keys down to each ``ros__parameters``."""
    for key_node, value in node.value:
        key = _key(key_node)
        if key == PARAMETERS_KEY:
            if not parts:
                where = _line(key_node)
                raise _FormatError(f'{PARAMETERS_KEY} outside a node section, line {where}')
            section = _section_key(parts, key_node)
            params: dict[str, Any] = {}
            if isinstance(value, MappingNode):
                _parameters(value, '', params)
            elif not (isinstance(value, ScalarNode) and value.value == '' and not value.style):
                raise _FormatError(
                    f'{section}: {PARAMETERS_KEY} is not a mapping, line {_line(value)}'
                )
            shared = section.rsplit('/', 1)[-1] in ('*', '**')
            out.append(Section(section, params, f'{path}, section {section}', shared))
        elif isinstance(value, MappingNode):
            _node_sections(value, [*parts, key], out, path)
        else:
            where = '/'.join([*parts, key])
            raise _FormatError(
                f'{excerpt(where)}: expected a node section (a mapping with {PARAMETERS_KEY}), '
                f'line {_line(value)}'
            )


def _section_key(parts: list[str], key_node: Node) -> str:
    tokens = [t for part in parts for t in part.split('/') if t]
    joined = '/' + '/'.join(tokens)
    if not tokens or not all(_SECTION_TOKEN.fullmatch(t) for t in tokens):
        raise _FormatError(
            f'{excerpt("/".join(parts))}: not a node name or pattern (/NS/NODE, * and ** '
            f'wildcards), line {_line(key_node)}'
        )
    return joined


def _parameters(node: MappingNode, prefix: str, out: dict[str, Any]) -> None:
    for key_node, value in node.value:
        key = _key(key_node)
        name = prefix + key
        if not _NAME.fullmatch(name):
            raise _FormatError(f'{excerpt(name)} is not a parameter name, line {_line(key_node)}')
        if isinstance(value, MappingNode):
            _parameters(value, name + '.', out)
        else:
            out[name] = _value(value, name)


def _key(node: Node) -> str:
    if not isinstance(node, ScalarNode) or node.value == '':
        raise _FormatError(f'a key that is not a name, line {_line(node)}')
    return node.value


def _value(node: Node | None, name: str, lines: bool = True) -> Any:
    """A parameter value as rcl reads it: a scalar or a list of scalars of one type
    (``lines``: say on which line of the file something is wrong)."""

    def at(node: Node) -> str:
        return f', line {_line(node)}' if lines else ''

    if node is None:
        raise _FormatError(f'{name}: no value')
    if isinstance(node, ScalarNode):
        return scalar_value(node.value, quoted=bool(node.style))
    if isinstance(node, SequenceNode):
        if not node.value:
            raise _FormatError(f'{name}: an empty list has no type{at(node)}')
        items = []
        for item in node.value:
            if not isinstance(item, ScalarNode):
                raise _FormatError(f'{name}: a list may hold only plain values{at(item)}')
            items.append(scalar_value(item.value, quoted=bool(item.style)))
        if len({type(v) for v in items}) > 1:
            raise _FormatError(
                f'{name}: a list holds values of one type, got {excerpt(items)}{at(node)}'
            )
        return items
    raise _FormatError(f'{name}: a mapping is not a parameter value{at(node)}')


def scalar_value(text: str, quoted: bool = False) -> bool | int | float | str:
    """A YAML scalar typed as rcl's parameter parser types it (module docstring)."""
    if quoted:
        return text
    if text in _BOOLS:
        return _BOOLS[text]
    if _C_INT.fullmatch(text):
        digits = text.lstrip('+-')
        if digits[:2] in ('0x', '0X'):
            value = int(digits, 16)
        else:  # C's strtol: a leading 0 is octal
            value = int(digits, 8 if digits.startswith('0') else 10)
        value = -value if text.startswith('-') else value
        if -INT64 <= value < INT64:
            return value
    if text in _YAML_SPECIAL:
        return _YAML_SPECIAL[text]
    if _C_DOUBLE.fullmatch(text):
        value = float(text)
        if math.isfinite(value) or 'inf' in text.lower() or 'nan' in text.lower():
            return value
    return text  # includes overflowing doubles, which rcl keeps as strings


def section_pattern(key: str) -> re.Pattern[str]:
    """The fully qualified node names a section key matches: ``*`` one token, ``**``
    any number of them (``/**``: every node)."""
    parts = []
    for token in key.strip('/').split('/'):
        if token == '**':
            parts.append(r'(?:/[^/]+)*')
        elif token == '*':
            parts.append(r'/[^/]+')
        else:
            parts.append('/' + re.escape(token))
    return re.compile(''.join(parts))


def _line(node: Node) -> int:
    return node.start_mark.line + 1
