"""Full ``ros2msg`` definition text of a message type, laid out as rosbag2 writes it.

rosbag2 (Jazzy, ``LocalMessageDefinitionSource``) stores in each MCAP schema the type's
own ``.msg`` file as-is, then every nested type once, depth first, dependencies of one
file in sorted order, each as ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n"`` and its text.
Only primitive types are left out (``builtin_interfaces/Time`` is included). Readers
such as rosbags and Foxglove need every nested definition to decode a message.

The ``.msg`` files are looked up under ``share/<pkg>/msg/``: through the ament index when
it is set up, else under the prefixes of AMENT_PREFIX_PATH / COLCON_PREFIX_PATH and the
Python prefix (the PyPI wheels install ``share/`` there without setting any variable).
"""

from __future__ import annotations

import functools
import importlib
import os
import re
import sys
from pathlib import Path

SEPARATOR = '=' * 80

PRIMITIVE_TYPES = frozenset(
    {
        'bool',
        'byte',
        'char',
        'float32',
        'float64',
        'int8',
        'uint8',
        'int16',
        'uint16',
        'int32',
        'uint32',
        'int64',
        'uint64',
        'string',
        'wstring',
    }
)

# The first token of a field line, without array and string bounds: `pkg/Type`, `Type`,
# `float64[9]`, `string<=10`, `Point[<=3]`.
_FIELD_TYPE = re.compile(r'^\s*(?:([A-Za-z][A-Za-z0-9_]*)/)?([A-Za-z][A-Za-z0-9_]*)')


class MessageDefinitionError(LookupError):
    """A message type or one of its nested types has no .msg file where we looked."""


def _prefixes() -> list[Path]:
    """Install prefixes to search for ``share/<pkg>``, first match wins."""
    prefixes: list[Path] = []
    for variable in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH'):
        for entry in os.environ.get(variable, '').split(os.pathsep):
            if entry:
                prefixes.append(Path(entry))
    prefixes.append(Path(sys.prefix))
    return prefixes


@functools.lru_cache(maxsize=256)
def package_share_directory(package: str) -> Path:
    """``share/<package>`` of an installed ROS package, with or without the ament index.

    Raises :class:`MessageDefinitionError` when no prefix has it.
    """
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )

        try:
            return Path(get_package_share_directory(package))
        except (PackageNotFoundError, LookupError, ValueError, OSError):
            pass
    except ImportError:
        pass
    for prefix in _prefixes():
        share = prefix / 'share' / package
        if share.is_dir():
            return share
    raise MessageDefinitionError(
        f'package {package!r} not found (looked in the ament index and under '
        f'{", ".join(str(p) for p in _prefixes())})'
    )


def split_type_name(type_name: str) -> tuple[str, str]:
    """``'nav_msgs/msg/Odometry'`` or ``'nav_msgs/Odometry'`` -> ``('nav_msgs', 'Odometry')``."""
    parts = type_name.strip('/').split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise MessageDefinitionError(f'not a message type name: {type_name!r} (expected pkg/msg/Type)')


@functools.lru_cache(maxsize=512)
def msg_file_text(package: str, name: str) -> str:
    """The text of ``share/<package>/msg/<name>.msg``, exactly as installed."""
    path = package_share_directory(package) / 'msg' / f'{name}.msg'
    try:
        return path.read_text(encoding='utf-8')
    except OSError as err:
        raise MessageDefinitionError(f'{package}/msg/{name}: cannot read {path}: {err}') from None


def msg_dependencies(text: str, package: str) -> list[str]:
    """Nested (non-primitive) types of a .msg text as sorted ``pkg/Type`` names.

    A type without a package is of the file's own package; ``Header`` is std_msgs'.
    """
    dependencies: set[str] = set()
    for raw_line in text.splitlines():
        line = raw_line.split('#', 1)[0]
        if not line.strip():
            continue
        match = _FIELD_TYPE.match(line)
        if match is None:
            continue
        dep_package, dep_name = match.group(1), match.group(2)
        if dep_package is None:
            if dep_name in PRIMITIVE_TYPES:
                continue
            dep_package = 'std_msgs' if dep_name == 'Header' else package
        dependencies.add(f'{dep_package}/{dep_name}')
    return sorted(dependencies)


@functools.lru_cache(maxsize=256)
def full_definition(type_name: str) -> str:
    """The schema text rosbag2 writes for ``type_name`` (e.g. ``nav_msgs/msg/Odometry``)."""
    package, name = split_type_name(type_name)
    seen: set[str] = set()

    def append(package: str, name: str, depth: int) -> str:
        if depth <= 0:
            raise MessageDefinitionError(f'{type_name}: nested types too deep (a cycle?)')
        text = msg_file_text(package, name)
        for dependency in msg_dependencies(text, package):
            if dependency in seen:
                continue
            seen.add(dependency)
            dep_package, dep_name = dependency.split('/')
            text += f'\n{SEPARATOR}\nMSG: {dependency}\n'
            text += append(dep_package, dep_name, depth - 1)
        return text

    return append(package, name, 50)


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type`` (rosidl_runtime_py if installed, else import)."""
    try:
        from rosidl_runtime_py.utilities import get_message

        return get_message(type_name)
    except ImportError:
        pass
    parts = type_name.split('/')
    if len(parts) != 3:
        raise ValueError(f'not a message type name: {type_name!r}')
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f'message type {type_name} is not installed') from None
