"""The give-way rule in the system's composition (LockstepSystem through bench/fleet_cores.py):
a corridor and a bottleneck too narrow for two clear, every vehicle at its goal and no
contact, judged by bench/bench_swarm.py's own geometry on the recorded positions."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from apf_world.scenario import load_scenario, parse_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'bench'))

import bench_swarm
from bench_fleet import make_fleet
from fleet_cores import CONTROL_PERIOD, fly_fleet

# A corridor 2.29 m wide that held both vehicles at its middle for 90 s before the rule.
CORRIDOR_SEED = 2026027


def judged(raw: dict, **options) -> dict:
    run = fly_fleet(parse_scenario(raw), **options)
    times = CONTROL_PERIOD * np.arange(len(run.track))
    return bench_swarm.judge(raw, times, run.track[:, :, :2])


def test_head_on_in_a_corridor_the_vehicle_that_gives_way_backs_out_and_both_reach():
    raw = make_fleet('corridor', 2, np.random.default_rng(CORRIDOR_SEED))
    flown = judged(raw, max_time=60.0)
    assert flown['reached'] == 2
    assert flown['contacts'] == 0
    assert flown['gap'] > 0.0
    assert max(flown['ratios']) < 3.0  # both through within 60 s
    # Without the rule the same field is held up.
    held = judged(raw, max_time=60.0, give_way=False)
    assert held['reached'] < 2


def test_a_bottleneck_that_fits_one_clears_both_ways():
    raw = bench_swarm.bottleneck(2, np.random.default_rng(3))
    gap = raw['obstacles'][1]['polygon'][0][1] - raw['obstacles'][0]['polygon'][2][1]
    assert gap < 4.0 * bench_swarm.RADIUS  # one vehicle at a time, not two abreast
    flown = judged(raw, max_time=60.0)
    assert flown['reached'] == 2
    assert flown['contacts'] == 0


def test_the_ring_scenarios_are_the_benchs_rings():
    root = Path(__file__).resolve().parent / 'scenarios'
    for n in (8, 16):
        flown = load_scenario(str(root / f'fleet_ring{n}.yaml'))
        drawn = parse_scenario(bench_swarm.ring(n))
        assert len(flown.vehicles) == n
        for a, b in zip(flown.vehicles, drawn.vehicles, strict=True):
            np.testing.assert_allclose(a.start, b.start, atol=1e-3)
            np.testing.assert_allclose(a.goal, b.goal, atol=1e-3)
            np.testing.assert_allclose(a.start, -(a.goal - 10.0) + 10.0, atol=2e-4)  # opposite
