"""Each node executable starts, exposes its parameters on the graph, and stops cleanly.

These run the installed console scripts (what `ros2 run` starts after `colcon build`).
"""

import signal
import subprocess
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from ros_helpers import call_service, executable, spin_until, start, stop

# executable, node name, a parameter it declares, its default
NODES = [
    ('apf_planner_node', 'apf_planner', 'method', 'hybrid'),
    ('quad_sim_node', 'quad_sim', 'physics_step', 0.001),
    ('quad_controller_node', 'quad_controller', 'control_rate', 100.0),
]


@pytest.fixture
def probe():
    context = Context()
    rclpy.init(context=context)
    node = Node('lifecycle_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()


@pytest.mark.parametrize(('exe', 'name', 'param', 'default'), NODES)
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_node_starts_exposes_parameters_and_exits_cleanly(probe, exe, name, param, default, sig):
    node, executor = probe
    ns = f'/lifecycle_{exe}_{sig.name.lower()}'
    proc = start(exe, '-r', f'__ns:={ns}')
    try:
        client = AsyncParameterClient(node, f'{ns}/{name}')
        assert spin_until(executor, lambda: client.services_are_ready(), 30.0), 'no services'
        result = call_service(executor, lambda: client.get_parameters([param, 'use_sim_time']))
        values = [v for v in result.values]
        assert values[0].type != 0, f'{param} is not declared'
        got = {
            1: None,
            2: values[0].integer_value,
            3: values[0].double_value,
            4: values[0].string_value,
        }.get(values[0].type, values[0].bool_value)
        assert got == default
        described = call_service(executor, lambda: client.describe_parameters([param]))
        assert described.descriptors[0].description, f'{param} has no description'
    finally:
        code, output = stop(proc, sig)
    assert code == 0, output
    assert 'Traceback' not in output
    assert 'up' in output  # the node logged that it is up


@pytest.mark.parametrize(
    ('exe', 'bad', 'named'),
    [
        ('apf_planner_node', 'method:=astar', 'method'),
        ('quad_sim_node', 'physics_step:=-1.0', 'physics_step'),
        ('quad_controller_node', 'control_rate:=fast', 'control_rate'),
    ],
)
def test_bad_parameter_is_refused_with_a_clear_message(exe, bad, named):
    proc = start(exe, '-p', bad)
    output, _ = proc.communicate(timeout=60.0)
    assert proc.returncode == 2, output
    assert named in output and 'Traceback' not in output


@pytest.mark.parametrize('exe', [n[0] for n in NODES])
def test_help_lists_parameters(exe):
    result = subprocess.run(
        [executable(exe), '--help'], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0
    assert 'usage:' in result.stdout and 'parameters:' in result.stdout


def slalom_scenario(path: Path) -> Path:
    """A 300 m square field with 586 posts along its diagonal and boundary points every
    2 mm: the planner takes several seconds over one plan (most of it checking its
    84,000-step path against the posts)."""
    lines = ['name: slalom', 'field: {size: [300.0, 300.0]}', 'start: [1.0, 1.0]']
    lines += ['goal: [299.0, 299.0]', 'obstacles:']
    for i in range(4, 297):
        for k, (x, y) in enumerate(((i - 0.6, i + 0.6), (i + 0.6, i - 0.6))):
            if min(x, y) > 3.0 and max(x, y) < 297.0:
                lines.append(
                    f'  - {{name: p{i}_{k}, circle: {{center: [{x}, {y}], radius: 0.3}}}}'
                )
    lines += ['planner: {point_spacing: 0.002, step_size: 0.005, max_iterations: 1000000}']
    path.write_text('\n'.join(lines) + '\n')
    return path


def test_a_long_plan_is_given_up_at_sigint_and_the_node_exits_0(probe, tmp_path):
    """The plan runs inside the node (its start-up plan); SIGINT only sets a flag, which
    the planner reads at every step: the node gives the plan up and exits at once."""
    node, executor = probe
    ns = '/long_plan'
    scenario = slalom_scenario(tmp_path / 'slalom.yaml')
    proc = start('apf_planner_node', '-r', f'__ns:={ns}', '-p', f'scenario_file:={scenario}')
    try:
        up = spin_until(
            executor, lambda: ('apf_planner', ns) in node.get_node_names_and_namespaces(), 60.0
        )
        assert up, 'the planner never came up'
        time.sleep(1.0)  # the start-up plan is under way
    finally:
        code, output = stop(proc, signal.SIGINT, timeout=15.0)
    assert code == 0, output
    assert 'plan 1 (start-up) given up: stopping' in output, output
    assert 'Traceback' not in output
