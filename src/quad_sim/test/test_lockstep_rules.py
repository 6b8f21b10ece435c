"""The simulator's rules of time without ROS: which command answers the period, when a
period may be integrated (every command, the timeout, the planners' answers, the pace),
the verdicts that hold sim time, and the start gate."""

from __future__ import annotations

import pytest

from apf_common.contracts.mission_status import COLLIDED, REACHED
from apf_common.contracts.replan_sync import SyncAnswer, SyncFollower
from quad_sim.lockstep_rules import (
    AHEAD,
    LATE,
    NOW,
    LockstepTurn,
    MissionVerdicts,
    Pacer,
    ReplanWait,
    command_timing,
)
from quad_sim.start_gate import StartGate, gate_pairs

MS = 1_000_000


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, text: str) -> None:
        self.lines.append(('info', text))

    def error(self, text: str) -> None:
        self.lines.append(('error', text))


def test_a_command_answers_the_period_of_its_stamp():
    assert command_timing(20 * MS, 20 * MS) == NOW
    assert command_timing(0, 20 * MS) == LATE
    assert command_timing(40 * MS, 20 * MS) == AHEAD


def test_the_flight_starts_once_every_vehicle_commanded_then_each_period_waits_for_all():
    turn = LockstepTurn(['uav1', 'uav2'], timeout=5.0)
    assert not turn.command(0)  # uav2 has not commanded yet
    assert turn.missing == ['uav2'] and not turn.due(0.1)
    assert turn.command(1) and turn.started
    assert turn.due(0.0)
    turn.advanced()
    assert turn.missing == ['uav1', 'uav2'] and not turn.due(4.9)
    assert turn.command(0) and not turn.due(1.0)
    # The timeout: integrated with the last commands held, and counted.
    assert turn.due(5.0) and turn.timeouts == 1
    assert turn.due(6.0) and turn.timeouts == 2


def test_a_late_odometry_is_answered_by_its_stamp():
    # The odometry handed out at 40 ms was measured at 20 ms: its answer is stamped 20 ms.
    assert command_timing(20 * MS, 40 * MS, 20 * MS) == NOW
    assert command_timing(10 * MS, 40 * MS, 20 * MS) == LATE
    assert command_timing(30 * MS, 40 * MS, 20 * MS) == LATE  # between: answers nothing
    assert command_timing(50 * MS, 40 * MS, 20 * MS) == AHEAD


def test_a_period_without_odometry_awaits_no_command_of_that_vehicle():
    turn = LockstepTurn(['uav1', 'uav2'], timeout=5.0)
    # Before the start: a period nobody was handed odometry in may go on...
    turn.expect([False, False])
    assert turn.all_answered and turn.due(0.0) and not turn.started
    # ...one that awaits a command waits for it, without a timeout.
    turn.advanced()
    turn.expect([True, False])
    assert turn.missing == ['uav1'] and not turn.due(100.0) and turn.timeouts == 0
    assert not turn.command(0)  # uav2 has not commanded yet: not started
    assert turn.all_answered and turn.due(0.0)
    turn.advanced()
    turn.expect([False, True])
    assert turn.command(1) and turn.started
    # Started: the timeout applies again.
    turn.advanced()
    turn.expect([True, True])
    assert not turn.due(4.9) and turn.due(5.0) and turn.timeouts == 1


def follower_waiting_for(check_ns: int) -> SyncFollower:
    follower = SyncFollower()
    answer = SyncAnswer(0, 0, 0, True, check_ns, 100 * MS, 1, 'start-up')
    follower.on_answer(answer)
    return follower


def test_a_period_past_a_check_waits_for_the_planners_answer_then_gives_it_up():
    follower = follower_waiting_for(500 * MS)
    wait = ReplanWait(timeout=2.0)
    # Before the check's time plus the latency, nothing waits.
    assert wait.blocks([follower, None], 100 * MS, 20 * MS, now=0.0) == (False, [])
    assert wait.blocks([follower, None], 620 * MS, 20 * MS, now=10.0) == (True, [])
    assert wait.blocks([follower, None], 620 * MS, 20 * MS, now=11.9) == (True, [])
    assert wait.blocks([follower, None], 620 * MS, 20 * MS, now=12.1) == (False, [0])
    never = ReplanWait(timeout=0.0)
    assert never.blocks([follower], 620 * MS, 20 * MS, now=1e6) == (True, [])


def test_the_pace_follows_the_real_time_factor_and_restarts_far_behind():
    pacer = Pacer(rtf=2.0, period_ns=20 * MS)
    pacer.restart(100.0, 0)
    assert not pacer.due(100.005, 0)  # 10 ms of sim time allowed, a period is 20
    assert pacer.due(100.010, 0)
    # Far behind (a stalled machine): due, and the pace starts again from now.
    assert pacer.due(110.0, 40 * MS)
    assert (pacer.wall, pacer.sim_ns) == (110.0, 40 * MS)


def test_a_fleets_verdict_holds_sim_time_once_every_vehicle_has_its_own():
    single = MissionVerdicts(1)
    assert single.verdict(0, REACHED) and single.held == REACHED
    assert not single.verdict(0, COLLIDED) and single.held == REACHED
    fleet = MissionVerdicts(2)
    assert fleet.verdict(0, REACHED) and fleet.held is None
    assert not fleet.verdict(0, COLLIDED)  # one verdict per vehicle
    assert fleet.verdict(1, COLLIDED) and fleet.held == COLLIDED


def test_the_start_gate_opens_when_every_pair_is_matched_or_after_its_timeout():
    pairs = gate_pairs('quad_controller:quad/odom rec:/clock', '/uav1')
    assert pairs == [('/uav1/quad_controller', '/uav1/quad/odom'), ('/uav1/rec', '/clock')]
    with pytest.raises(ValueError, match='"node:topic"'):
        gate_pairs('quad_controller')
    graph: dict[str, set[str]] = {'/uav1/quad/odom': {'/uav1/quad_controller'}}
    now = [0.0]
    log = Log()
    gate = StartGate(pairs, 3.0, lambda t: graph.get(t, set()), log, clock=lambda: now[0])
    assert not gate.check() and gate.missing() == [('/uav1/rec', '/clock')]
    now[0] = 0.01
    graph['/clock'] = {'/uav1/rec'}
    assert not gate.check()  # looked 10 ms ago: not yet again
    now[0] = 0.1
    assert gate.check() and gate.open
    assert log.lines[-1][1].startswith('start gate open after 0.10 s')
    late = StartGate(pairs, 3.0, lambda t: set(), log, clock=lambda: now[0])
    now[0] = 3.2
    assert late.check() and log.lines[-1][0] == 'error'
