"""The docs' tables of topics and QoS are the code's: docs/interfaces.md (every topic and
its publisher's QoS), docs/controller.md and docs/simulator.md (each node's topics, in and
out). The nodes are built in the configurations that change their topics (lockstep and
replan_sync, moving obstacles, a map) and their publishers and subscriptions read back
from rclpy, so a QoS changed in the code and not in the docs (or the reverse) fails here.

A QoS cell names the profile of the default configuration first and, in parentheses, the
others; profiles are compared by value (EVENTS and SYNC are the same profile)."""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

from apf_common import qos

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / 'test' / 'scenarios'
MAP_SCENARIO = ROOT / 'src' / 'apf_world' / 'apf_world' / 'scenarios' / 'turtlebot3_world.yaml'
PROFILES = {name: value for name, value in vars(qos).items() if isinstance(value, QoSProfile)}
# rclpy's own topics, on every node (its time source subscribes /clock with use_sim_time).
RCLPY_TOPICS = {'rosout', 'parameter_events'}
RCLPY_IN = {'clock'}
# Topics a node creates only when something happens in flight, with why.
LAZY = {
    'quad/evasion': 'the controller creates its publisher at the first evasive action',
}
try:
    import tf2_msgs.msg  # noqa: F401
except ImportError:  # not among ROS 2's PyPI wheels: the simulator publishes no /tf then
    LAZY.update(dict.fromkeys(('tf', 'tf_static'), 'published only where tf2_msgs is'))


def topic_table(doc: str) -> dict[str, tuple[list[str], str]]:
    """The rows of the ``| topic | type | QoS | ...`` table of ``docs/<doc>``: topic (without
    a leading /) -> (the QoS names of its cell, in order; the last cell). Each topic once."""
    lines = (ROOT / 'docs' / doc).read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith('| topic | type | QoS |'))
    rows: dict[str, tuple[list[str], str]] = {}
    for line in lines[start + 2 :]:
        if not line.startswith('|'):
            break
        cells = [c.strip() for c in re.split(r'(?<!\\)\|', line)[1:-1]]
        topic = cells[0].strip('`').lstrip('/')
        assert topic not in rows, f'docs/{doc}: {topic} is listed twice'
        names = [n for n in re.findall(r'\b[A-Z][A-Z_]+\b', cells[2]) if n in PROFILES]
        assert names, f'docs/{doc}: {topic}: no QoS of apf_common.qos in {cells[2]!r}'
        rows[topic] = (names, cells[-1])
    return rows


@contextmanager
def built(make: Callable[[Context, list[Parameter]], object], **params) -> Iterator[object]:
    context = Context()
    rclpy.init(context=context)
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    node = make(context, overrides)
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


def endpoints(node) -> list[tuple[str, str, QoSProfile]]:
    """(direction 'out' or 'in', topic without the leading /, QoS) of a node's endpoints."""
    found = [('out', p.topic_name, p.qos_profile) for p in node.publishers]
    found += [
        ('in', s.topic_name, s.qos_profile)
        for s in node.subscriptions
        if s.topic_name.lstrip('/') not in RCLPY_IN
    ]
    return [(d, t.lstrip('/'), q) for d, t, q in found if t.lstrip('/') not in RCLPY_TOPICS]


def _sim(context, overrides):
    from quad_sim.sim_node import SimNode

    return SimNode(context=context, parameter_overrides=overrides)


def _controller(context, overrides):
    from quad_controller.controller_node import ControllerNode

    return ControllerNode(context=context, parameter_overrides=overrides)


def _planner(context, overrides):
    from apf_planner.planner_node import PlannerNode

    return PlannerNode(context=context, parameter_overrides=overrides)


def _monitor(context, overrides):
    from apf_mission.monitor_node import MonitorNode

    return MonitorNode(context=context, parameter_overrides=overrides)


LOCKSTEP = {'lockstep': True, 'replan_sync': True}
# Each node's configurations: the default one first.
CONFIGURATIONS = {
    'sim': (
        _sim,
        [
            {},
            LOCKSTEP,
            {'scenario_file': str(SCENARIOS / 'moving.yaml')},
            {'scenario_file': str(MAP_SCENARIO)},
            {'scenario_file': str(SCENARIOS / 'sensed.yaml')},
            {'scenario_file': str(SCENARIOS / 'noisy.yaml')},  # sensor, truth and wind
        ],
    ),
    'controller': (
        _controller,
        [
            {},
            {'replan_sync': True},
            {'evasion': False},
            {'scenario_file': str(SCENARIOS / 'sensed.yaml')},  # its scans
        ],
    ),
    'planner': (
        _planner,
        [{}, {'replan_sync': True}, {'scenario_file': str(SCENARIOS / 'sensed.yaml')}],
    ),
    'mission monitor': (_monitor, [{}]),
}


@pytest.fixture(scope='module')
def seen() -> dict[str, list[list[tuple[str, str, QoSProfile]]]]:
    """Each node's endpoints, one list per configuration (the default's first)."""
    out = {}
    for name, (make, configurations) in CONFIGURATIONS.items():
        out[name] = []
        for params in configurations:
            with built(make, **params) as node:
                out[name].append(endpoints(node))
    return out


def _profiles(names: list[str]) -> list[QoSProfile]:
    return [PROFILES[n] for n in names]


def _check_rows(doc, rows, used, default):
    """``used``: topic -> the QoS profiles the code gives it over the configurations;
    ``default``: topic -> the default configuration's."""
    for topic, (names, _) in rows.items():
        if topic not in used:
            assert topic in LAZY, f'docs/{doc}: {topic} is not a topic of the code'
            continue
        for profile in used[topic]:
            assert profile in _profiles(names), (
                f'docs/{doc}: {topic} is listed with {", ".join(names)}; the code uses '
                f'{[n for n, p in PROFILES.items() if p == profile]}'
            )
        if topic in default:
            assert PROFILES[names[0]] in default[topic], (
                f'docs/{doc}: {topic}: {names[0]} first, but the default configuration uses '
                f'{[n for n, p in PROFILES.items() if p in default[topic]]}'
            )
    for topic in used:
        assert topic in rows, f'docs/{doc}: the code has {topic}, the table does not'


@pytest.mark.parametrize(
    ('doc', 'node'), [('controller.md', 'controller'), ('simulator.md', 'sim')]
)
def test_a_node_s_table_is_its_topics_with_their_qos(seen, doc, node):
    rows = topic_table(doc)
    for direction in ('in', 'out'):
        used: dict[str, list[QoSProfile]] = {}
        default: dict[str, list[QoSProfile]] = {}
        for i, configuration in enumerate(seen[node]):
            for d, topic, profile in configuration:
                if d == direction:
                    used.setdefault(topic, []).append(profile)
                    if i == 0:
                        default.setdefault(topic, []).append(profile)
        mine = {t: r for t, r in rows.items() if r[1].startswith(direction)}
        _check_rows(doc, mine, used, default)


def test_the_interfaces_table_is_every_publisher_with_its_qos(seen):
    rows = topic_table('interfaces.md')
    used: dict[str, list[QoSProfile]] = {}
    default: dict[str, list[QoSProfile]] = {}
    for configurations in seen.values():
        for i, configuration in enumerate(configurations):
            for direction, topic, profile in configuration:
                if direction == 'out':
                    used.setdefault(topic, []).append(profile)
                    if i == 0:
                        default.setdefault(topic, []).append(profile)
    # Published by the user or by nodes of other projects (map servers): not built here.
    outside = {t: r for t, r in rows.items() if t not in used and t not in LAZY}
    assert set(outside) <= {'goal_pose'}, f'docs/interfaces.md: no publisher of {outside}'
    _check_rows(
        'interfaces.md', {t: r for t, r in rows.items() if t not in outside}, used, default
    )


def test_a_topic_is_listed_once_per_table():
    for doc in ('interfaces.md', 'controller.md', 'simulator.md'):
        assert topic_table(doc)  # each topic once: asserted while reading
