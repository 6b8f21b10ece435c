"""Every package.xml has an ``exec_depend`` for every ROS package and Python library that
its modules import, so that `rosdep install` on a full ROS install brings them all.

The imports of src/<pkg>/<pkg>/**.py are parsed with ast (top-level, lazy and optional
ones alike: an import inside ``try/except ImportError`` is still something a full install
should have). The package's tests need ``test_depend`` instead and are not checked here.
The first-party packages are checked against docs/interfaces.md by test_package_graph.py.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from source_imports import imported_modules

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))

# ROS packages: their rosdep key is their own name.
ROS_PACKAGES = frozenset(
    (
        'ament_index_python',
        'builtin_interfaces',
        'diagnostic_msgs',
        'geometry_msgs',
        'nav_msgs',
        'rcl_interfaces',
        'rclpy',
        'rosgraph_msgs',
        'rosidl_runtime_py',
        'sensor_msgs',
        'std_msgs',
        'tf2_msgs',
        'trajectory_msgs',
        'visualization_msgs',
    )
)
# Python libraries: their rosdep keys.
PYTHON_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'PIL': 'python3-pil',
}
# Libraries with no rosdep key: the package.xml must say so in a comment naming them
# (how they are installed instead), rather than declare a key that does not resolve.
# zstandard and lz4 are mcap's own requirements: they come with it.
NO_ROSDEP_KEY = frozenset(('mcap', 'zstandard', 'lz4'))


def rosdep_key(module: str, first_party: set[str]) -> str | None:
    """The key a package.xml declares for ``module``; None for the standard library and
    for modules with no key. Raises KeyError for a module this check does not know."""
    if module in sys.stdlib_module_names or module in NO_ROSDEP_KEY:
        return None
    if module in first_party or module in ROS_PACKAGES:
        return module
    return PYTHON_KEYS[module]


def declared(package_xml: str) -> tuple[set[str], str]:
    """(the exec_depend keys, the text of every comment) of a package.xml."""
    root = ET.fromstring(
        package_xml, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    )
    depends = {e.text.strip() for e in root.iter('exec_depend') if e.text}
    depends |= {e.text.strip() for e in root.iter('depend') if e.text}
    comments = ' '.join(e.text or '' for e in root.iter(ET.Comment))
    return depends, comments


def missing_depends(package_xml: str, sources: dict[str, str], first_party: set[str]) -> list[str]:
    """What a package.xml lacks for the modules ``sources`` (name -> source text)."""
    depends, comments = declared(package_xml)
    own = ET.fromstring(package_xml).findtext('name')
    problems: list[str] = []
    for name, source in sorted(sources.items()):
        for module in sorted(imported_modules(source) - {own}):
            try:
                key = rosdep_key(module, first_party)
            except KeyError:
                problems.append(f'{name} imports {module}: no rosdep key known (add it here)')
                continue
            if key is not None and key not in depends:
                problems.append(f'{name} imports {module}: no <exec_depend>{key}</exec_depend>')
            elif module in NO_ROSDEP_KEY and module not in comments:
                problems.append(f'{name} imports {module}: no comment says how it is installed')
    return problems


def _sources(package: str) -> dict[str, str]:
    modules = sorted((SRC / package / package).rglob('*.py'))
    return {str(p.relative_to(ROOT)): p.read_text() for p in modules}


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_has_an_exec_depend_for_every_import(package):
    xml = (SRC / package / 'package.xml').read_text()
    assert missing_depends(xml, _sources(package), set(PACKAGES)) == []


SYNTHETIC_XML = """<?xml version="1.0"?>
<package format="3">
  <name>demo</name>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>apf_common</exec_depend>
</package>
"""

SYNTHETIC_MODULE = """
import json
import numpy as np
from rclpy.node import Node
from apf_common import topics
try:
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None
def later():
    import yaml
    from mcap.writer import Writer
    import some_unknown_library
"""


def test_the_check_finds_what_a_package_xml_lacks():
    """The check can fail: an optional import, a lazy one, a library with no key and
    no comment, and a module it has no key for are all reported; the standard library,
    the declared and the first-party ones are not."""
    problems = missing_depends(SYNTHETIC_XML, {'demo.py': SYNTHETIC_MODULE}, {'apf_common'})
    assert problems == [
        'demo.py imports mcap: no comment says how it is installed',
        'demo.py imports some_unknown_library: no rosdep key known (add it here)',
        'demo.py imports tf2_msgs: no <exec_depend>tf2_msgs</exec_depend>',
        'demo.py imports yaml: no <exec_depend>python3-yaml</exec_depend>',
    ]
    fixed = SYNTHETIC_XML.replace(
        '</package>',
        '  <exec_depend>tf2_msgs</exec_depend>\n  <exec_depend>python3-yaml</exec_depend>\n'
        '  <!-- mcap: no rosdep key; installed with pip -->\n</package>',
    )
    problems = missing_depends(fixed, {'demo.py': SYNTHETIC_MODULE}, {'apf_common'})
    assert problems == ['demo.py imports some_unknown_library: no rosdep key known (add it here)']


def test_an_undeclared_first_party_package_is_reported():
    xml = SYNTHETIC_XML.replace('  <exec_depend>apf_common</exec_depend>\n', '')
    problems = missing_depends(xml, {'demo.py': 'import apf_common'}, {'apf_common'})
    assert problems == ['demo.py imports apf_common: no <exec_depend>apf_common</exec_depend>']
