"""The docs' parameter tables are the nodes' ``PARAMS``: every parameter of the simulator
(docs/simulator.md) and the planner (docs/planner.md) is in its node's table with the
default the code declares, and the tables have no other; the planner's table gives the
code's ranges; the controller's reactive layer (docs/controller.md: the rest of its
parameters are left to ``--help``) and the replan protocol's shared parameters
(docs/interfaces.md) have their code's defaults. And the defaults the nodes share exist
once: 'use the default' is one spelling (``FROM_FILE``), the planner's prediction speed
is the controller's speed limit."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from apf_common.params import FROM_FILE, ParamSpec
from apf_planner.planner_node import PARAMS as PLANNER
from quad_controller.controller_node import PARAMS as CONTROLLER
from quad_sim.sim_node import PARAMS as SIM

DOCS = Path(__file__).resolve().parents[1] / 'docs'
NODES = {'simulator.md': SIM, 'planner.md': PLANNER}
BY_NODE = {'planner': PLANNER, 'sim': SIM, 'controller': CONTROLLER}


def parameter_table(doc: str, header: str = '| parameter | default |') -> dict[str, list[str]]:
    """The rows of the table of ``docs/<doc>`` whose header starts with ``header``: each name
    of the first cell -> the row's cells."""
    lines = (DOCS / doc).read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header))
    rows: dict[str, list[str]] = {}
    for line in lines[start + 2 :]:
        if not line.startswith('|'):
            break
        cells = [c.strip() for c in re.split(r'(?<!\\)\|', line)[1:-1]]
        for name in re.findall(r'`(\w+)`', cells[0]):
            assert name not in rows, f'docs/{doc}: {name} is listed twice'
            rows[name] = cells
    return rows


def documented_default(cell: str, spec: ParamSpec) -> object:
    """The default a cell gives, in the type of the spec's (numbers before their unit)."""
    text = cell.strip('`')
    if isinstance(spec.default, bool):
        return {'true': True, 'false': False}.get(text.lower(), text)
    if isinstance(spec.default, tuple):
        numbers = re.fullmatch(r'\[([^\]]*)\]', text)
        return tuple(float(v) for v in numbers.group(1).split(',')) if numbers else text
    if isinstance(spec.default, int | float):
        number = re.match(r'^[-+]?[\d_]*\.?\d+(?:e[-+]?\d+)?', text.replace(',', ''))
        return float(number.group(0).replace('_', '')) if number else text
    return '' if text in ("''", '""', '(empty)') else text.strip("'")


def check_default(doc: str, name: str, cell: str, spec: ParamSpec) -> None:
    got = documented_default(cell, spec)
    if isinstance(spec.default, float | int) and not isinstance(spec.default, bool):
        assert isinstance(got, float) and math.isclose(got, spec.default), (
            f'docs/{doc}: {name} default {cell!r}, the code {spec.default!r}'
        )
    else:
        assert got == spec.default, (
            f'docs/{doc}: {name} default {cell!r}, the code {spec.default!r}'
        )


@pytest.mark.parametrize('doc', sorted(NODES))
def test_every_parameter_is_documented_with_its_default(doc):
    rows = parameter_table(doc)
    specs = {spec.name: spec for spec in NODES[doc]}
    assert sorted(set(specs) - set(rows)) == [], f'docs/{doc}: parameters missing'
    assert sorted(set(rows) - set(specs)) == [], f'docs/{doc}: not parameters of the node'
    for name, spec in specs.items():
        check_default(doc, name, rows[name][1], spec)


def test_the_reactive_layer_s_parameters_are_documented_with_their_defaults():
    rows = parameter_table('controller.md')
    specs = {spec.name: spec for spec in CONTROLLER}
    layer = {name for name in specs if name == 'evasion' or name.startswith('evasion_')}
    assert set(rows) == layer
    for name in layer:
        check_default('controller.md', name, rows[name][1], specs[name])


def test_the_disturbance_rejection_s_parameters_are_documented_with_their_defaults():
    rows = parameter_table('controller.md', '| rejection parameter | default | range |')
    specs = {spec.name: spec for spec in CONTROLLER}
    rejection = {name for name in specs if name.startswith('disturbance_')}
    assert set(rows) == rejection
    for name in rejection:
        check_default('controller.md', name, rows[name][1], specs[name])
        spec = specs[name]
        if spec.choices:
            assert [c.strip() for c in rows[name][2].split(',')] == list(spec.choices)
        else:
            assert rows[name][2] == f'[{spec.min:g}, {spec.max:g}]', name


def test_the_replan_protocol_s_parameters_are_each_node_s():
    rows = parameter_table('interfaces.md', '| parameter | node | default |')
    assert rows
    for name, cells in rows.items():
        for node in re.split(r',\s*', cells[1]):
            spec = next(s for s in BY_NODE[node] if s.name == name)
            check_default('interfaces.md', name, cells[2].split(' (')[0], spec)


def test_the_planner_s_ranges_are_the_code_s():
    rows = parameter_table('planner.md')
    for spec in PLANNER:
        if spec.min is None or spec.max is None:
            continue
        bounds = re.match(r'^\[([-\d.e+]+), ([-\d.e+]+)\]', rows[spec.name][2])
        assert bounds, f'docs/planner.md: {spec.name}: no range in {rows[spec.name][2]!r}'
        assert (float(bounds.group(1)), float(bounds.group(2))) == (spec.min, spec.max), spec.name


def test_use_the_default_is_one_spelling_on_every_node():
    """A parameter that defaults to a file's value has FROM_FILE as its default and says
    'negative:'; no description offers 0 for 'the default'."""
    for spec in (*SIM, *CONTROLLER, *PLANNER):
        says = 'negative:' in spec.description
        assert says == (spec.default == FROM_FILE), spec.name
        if says:
            assert spec.min is not None and spec.min <= FROM_FILE, spec.name
        assert '0: arm_length' not in spec.description and '(or 0)' not in spec.description


def test_the_planner_predicts_at_the_controller_s_speed_limit_by_default():
    prediction = next(s for s in PLANNER if s.name == 'prediction_speed')
    speed = next(s for s in CONTROLLER if s.name == 'max_speed')
    assert prediction.default == speed.default
    assert prediction.max == speed.max  # any speed limit can be predicted


def test_the_gain_set_s_parameters_and_values_are_documented():
    """docs/controller.md ('Flying in gusts'): the node's gain-set parameters with their
    defaults and ranges, and the gust set's values as the code has them."""
    from quad_controller.gain_sets import GAIN_SETS, PARAMS

    rows = parameter_table('controller.md', '| gain parameter | default | range |')
    specs = {spec.name: spec for spec in PARAMS}
    assert set(rows) == set(specs)
    for name, spec in specs.items():
        check_default('controller.md', name, rows[name][1], spec)
        if spec.choices:
            assert [c.strip() for c in rows[name][2].split(',')] == list(spec.choices)
        else:
            assert rows[name][2] == f'[{spec.min:g}, {spec.max:g}]', name
    values = parameter_table('controller.md', '| gust set parameter | value |')
    assert {name: float(row[1]) for name, row in values.items()} == GAIN_SETS['gust']
