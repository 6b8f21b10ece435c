"""The fleet's loop: one vehicle is Simulation to the bit, vehicles collide with each other
at the step they touch, the world moves once per step whatever the number of vehicles."""

import math

import numpy as np
import pytest

from apf_world.scenario import parse_scenario
from apf_world.world import World
from quad_model.vehicle import VehicleParams
from quad_sim.dynamics import QuadrotorDynamics, QuadState
from quad_sim.fleet import VEHICLE, Fleet, FleetMember
from quad_sim.simulation import Simulation

PARAMS = VehicleParams()
HOVER = PARAMS.hover_rotor_speed
RADIUS = 0.32
DT = 0.001

SCENARIO = parse_scenario(
    {
        'field': {'size': [12.0, 8.0]},
        'start': [1.0, 1.0],
        'goal': [11.0, 7.0],
        'obstacles': [
            {'name': 'left', 'circle': {'center': [4.0, 6.0], 'radius': 0.8}},
            {'name': 'box', 'polygon': [[9.5, 0.5], [10.5, 0.5], [10.5, 1.5], [9.5, 1.5]]},
            {
                'name': 'mover',
                'circle': {'center': [2.0, 4.5], 'radius': 0.3},
                'velocity': [0.8, -0.6],
            },
        ],
    }
)
OPEN = parse_scenario(
    {'field': {'size': [12.0, 8.0]}, 'start': [1.0, 1.0], 'goal': [11.0, 7.0], 'obstacles': []}
)


def _state(position, velocity=(0.0, 0.0, 0.0)):
    state = QuadState.hover(position, PARAMS)
    state.velocity = np.array(velocity, dtype=float)
    return state


def _member(name, position, velocity=(0.0, 0.0, 0.0), radius=RADIUS, command=None):
    return FleetMember(
        name, QuadrotorDynamics(PARAMS), _state(position, velocity), radius, command
    )


@pytest.mark.parametrize('seed', [0, 1, 3, 4])
def test_a_fleet_of_one_is_simulation_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    start = _state([2.0, 2.5, 1.0], rng.uniform(-2.0, 2.0, size=3))
    commands = HOVER * rng.uniform(0.97, 1.03, size=(300, 4))
    sim = Simulation(QuadrotorDynamics(PARAMS), World(SCENARIO, RADIUS), start, DT)
    fleet = Fleet(
        [FleetMember('uav1', QuadrotorDynamics(PARAMS), start, RADIUS)],
        World(SCENARIO, RADIUS),
        DT,
    )
    hit = False
    for command in commands:
        sim.command = command
        fleet.set_command(0, command)
        contact = sim.advance(10)
        collided = fleet.advance(10)
        hit = hit or contact is not None
        assert fleet.vectors[0] == sim.vector  # exactly, every period
        assert collided == ([0] if contact is not None else [])
        assert fleet.contacts[0] == sim.contact
        assert [o.center.tolist() for o in fleet.world.obstacles if o.is_circle] == [
            o.center.tolist() for o in sim.world.obstacles if o.is_circle
        ]
    assert fleet.steps == sim.steps == 3000
    assert hit  # these flights end in a collision: the frozen path is compared too


def _head_on(gap=4.0, speed=1.0):
    a = _member('uav1', [4.0, 4.0, 1.0], (speed, 0.0, 0.0))
    b = _member('uav2', [4.0 + gap, 4.0, 1.0], (-speed, 0.0, 0.0))
    return Fleet([a, b], World(OPEN, RADIUS), DT)


def test_two_vehicles_flown_into_each_other_collide_at_the_step_they_touch_and_both_stop():
    fleet = _head_on()
    # Level at hover, each keeps its speed: the spheres touch when the gap of 4 m has
    # closed to 2 r, after (4 - 0.64) / 2 s = 1.68 s.
    collided = []
    for _ in range(300):
        collided += fleet.advance(10)
    assert sorted(collided) == [0, 1]
    a, b = fleet.contacts
    assert (a.kind, a.name, b.kind, b.name) == (VEHICLE, 'uav2', VEHICLE, 'uav1')
    assert a.time == b.time == pytest.approx(1.68, abs=1.5e-3)
    # At the step found, and not a step later: they overlap now, and did not one step before.
    distance = math.dist(a.position, b.position)
    assert distance < 2 * RADIUS <= distance + 2.0 * 1.0 * DT + 1e-6
    for i in range(2):
        s = fleet.vectors[i]
        assert s[0:3] == fleet.contacts[i].position  # frozen where it hit
        assert s[3:6] == (0.0, 0.0, 0.0) and s[13:17] == (0.0,) * 4
    assert fleet.time == pytest.approx(3.0)  # time goes on
    assert fleet.advance(100) == []  # contacts are reported once


def _brute_force(members, scenario, steps):
    """Every check at every step: the contacts (kind, name, step) of each vehicle."""
    world = World(scenario, RADIUS)
    dyn = [m.dynamics for m in members]
    s = [m.initial.to_vector() for m in members]
    cmd = [
        d.clip_command([HOVER] * 4 if m.command is None else m.command)
        for d, m in zip(dyn, members, strict=True)
    ]
    found = [None] * len(members)
    for k in range(1, steps + 1):
        flying = [i for i in range(len(s)) if found[i] is None]
        for i in flying:
            s[i] = dyn[i].rk4_step(s[i], cmd[i], DT)
        world.advance(DT)
        for i in flying:
            clearance, kind, name = world.nearest(s[i][0:3])
            if clearance + RADIUS - members[i].radius < 0.0:
                found[i] = (kind, name, k)
        for i in range(len(s)):
            for j in range(len(s)):
                if i == j or (i not in flying and j not in flying):
                    continue
                d = math.dist(s[i][0:3], s[j][0:3]) - members[i].radius - members[j].radius
                if d < 0.0 and found[i] is None:
                    found[i] = (VEHICLE, members[j].name, k)
        for i in flying:
            if found[i] is not None:
                s[i] = (*s[i][0:3], 0.0, 0.0, 0.0, *s[i][6:10], *[0.0] * 7)
    return found


RING = parse_scenario(
    {
        'field': {'size': [12.0, 8.0]},
        'start': [1.0, 1.0],
        'goal': [11.0, 7.0],
        'obstacles': [
            {'name': 'box', 'polygon': [[10.0, 0.5], [11.0, 0.5], [11.0, 1.5], [10.0, 1.5]]},
            {
                'name': 'mover',
                'circle': {'center': [1.0, 3.0], 'radius': 0.3},
                'velocity': [1.2, 0.4],
            },
        ],
    }
)


@pytest.mark.parametrize('seed', range(5))
def test_budgeted_pair_checks_find_the_same_steps_as_checking_every_step(seed):
    rng = np.random.default_rng(100 + seed)
    members = []
    for k in range(5):
        # On a ring round the field's middle, flying roughly towards it.
        angle = 2.0 * math.pi * k / 5 + rng.uniform(-0.2, 0.2)
        position = [6.0 + 2.5 * math.cos(angle), 4.0 + 2.5 * math.sin(angle), 1.0]
        position[2] += rng.uniform(-0.1, 0.1)
        heading = angle + math.pi + rng.uniform(-0.15, 0.15)
        speed = rng.uniform(0.5, 2.0)
        velocity = (speed * math.cos(heading), speed * math.sin(heading), 0.0)
        command = HOVER * rng.uniform(0.995, 1.005, size=4)
        radius = rng.uniform(0.2, 0.45)
        members.append(_member(f'uav{k + 1}', position, velocity, radius, command))
    expected = _brute_force(members, RING, 3000)
    fleet = Fleet(members, World(RING, RADIUS), DT)
    for _ in range(300):
        fleet.advance(10)
    got = [None if c is None else (c.kind, c.name, round(c.time / DT)) for c in fleet.contacts]
    assert got == expected
    assert sum(1 for c in got if c is not None and c[0] == VEHICLE) >= 2  # pairs did collide


def test_moving_obstacles_advance_once_per_physics_step_with_many_vehicles():
    members = [_member(f'uav{k}', [2.0 + 2.0 * k, 1.5, 1.0]) for k in range(4)]
    fleet = Fleet(members, World(SCENARIO, RADIUS), DT)
    alone = World(SCENARIO, RADIUS)
    for _ in range(100):
        assert fleet.advance(10) == []
    for _ in range(1000):
        alone.advance(DT)
    mover = next(o for o in fleet.world.obstacles if o.name == 'mover')
    assert (
        mover.center.tolist()
        == next(o for o in alone.obstacles if o.name == 'mover').center.tolist()
    )
    assert mover.center.tolist() == pytest.approx([2.8, 3.9], abs=1e-9)  # 1 s at (0.8, -0.6)
    assert fleet.world.time == pytest.approx(1.0)


def test_a_vehicle_of_its_own_radius_hits_an_obstacle_at_its_own_distance():
    big = 0.5
    members = [
        _member('big', [8.0, 1.0, 1.0], (1.0, 0.0, 0.0), radius=big),
        _member('small', [8.0, 6.0, 1.0]),
    ]
    fleet = Fleet(members, World(SCENARIO, RADIUS), DT)
    for _ in range(400):
        fleet.advance(10)
    contact = fleet.contacts[0]
    assert (contact.kind, contact.name) == ('obstacle', 'box')
    # The box's side x = 9.5 is touched at x = 9.5 - 0.5 (the world's radius: 9.18).
    assert contact.position[0] == pytest.approx(9.5 - big, abs=1.5e-3)
    assert fleet.contacts[1] is None


def test_vehicles_that_touch_at_the_start_are_in_contact_at_time_zero():
    fleet = Fleet(
        [
            _member('uav1', [4.0, 4.0, 1.0]),
            _member('uav2', [4.5, 4.0, 1.0]),
            _member('uav3', [8.0, 4.0, 1.0]),
        ],
        World(OPEN, RADIUS),
        DT,
    )
    assert [(c.kind, c.name, c.time) if c else None for c in fleet.contacts] == [
        (VEHICLE, 'uav2', 0.0),
        (VEHICLE, 'uav1', 0.0),
        None,
    ]
    with pytest.raises(ValueError, match='names must differ'):
        Fleet(
            [_member('a', [2.0, 2.0, 1.0]), _member('a', [6.0, 2.0, 1.0])], World(OPEN, RADIUS), DT
        )


def test_a_flying_vehicle_hits_a_stopped_one():
    # uav2 falls to the ground (motors off) and stays; uav1 flies into where it lies.
    a = _member('uav1', [4.0, 4.0, 0.4], (1.0, 0.0, 0.0))
    b = _member('uav2', [6.0, 4.0, 1.0], command=[0.0] * 4)
    fleet = Fleet([a, b], World(OPEN, RADIUS), DT)
    for _ in range(300):
        fleet.advance(10)
    assert fleet.contacts[1].kind == 'ground'
    assert (fleet.contacts[0].kind, fleet.contacts[0].name) == (VEHICLE, 'uav2')
    assert fleet.contacts[0].time > fleet.contacts[1].time
