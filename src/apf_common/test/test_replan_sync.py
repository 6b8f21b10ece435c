"""The lockstep replan protocol's pure part: answers, schedule, followers."""

import json

import pytest

from apf_common.contracts.replan_sync import (
    MAX_PENDING,
    AnswerReader,
    PeriodicStream,
    ReplanSchedule,
    StampedBuffer,
    SyncAnswer,
    SyncFollower,
    first_grid_stamp,
    parse_answer,
)

MS = 1_000_000


def answer(check_ms: int, replanned: bool = True, latency_ms: int = 100, **kw) -> SyncAnswer:
    check = check_ms * MS
    latency = latency_ms * MS
    fields = {
        'check_ns': check,
        'input_ns': check,
        'effective_ns': check + latency if check else 0,
        'replanned': replanned,
        'next_check_ns': check + 500 * MS,
        'latency_ns': latency,
        'plan_id': 1 if replanned else None,
        'reason': 'obstacle moved' if replanned else None,
    }
    fields.update(kw)
    return SyncAnswer(**fields)


def test_an_answer_survives_its_json_and_says_when_the_next_one_is_needed():
    a = answer(500)
    assert parse_answer(a.to_json()) == a
    assert a.hold_ns == 1000 * MS + 100 * MS
    assert answer(0, next_check_ns=None).hold_ns is None


@pytest.mark.parametrize(
    ('change', 'named'),
    [
        ({'check_ns': -1}, 'check_ns'),
        ({'check_ns': 1.5}, 'check_ns'),
        ({'input_ns': 1}, 'input_ns'),  # before its check
        ({'latency_ns': 0}, 'latency_ns'),
        ({'effective_ns': 7}, 'effective_ns'),
        ({'replanned': 'yes'}, 'replanned'),
        ({'next_check_ns': 500 * MS}, 'next_check_ns'),  # not after its check
        ({'plan_id': True}, 'plan_id'),
        ({'reason': 3}, 'reason'),
    ],
)
def test_a_malformed_answer_is_refused_naming_the_field(change, named):
    data = json.loads(answer(500).to_json())
    data.update(change)
    with pytest.raises(ValueError, match=named):
        parse_answer(json.dumps(data))


@pytest.mark.parametrize('text', ['', 'not json', '[1, 2]', '{"check_ns": 0}', 'x' * 5000])
def test_what_is_not_an_answer_is_refused(text):
    with pytest.raises(ValueError):
        parse_answer(text)


def test_the_schedule_is_in_whole_nanoseconds():
    schedule = ReplanSchedule.from_seconds(0.5, 0.1)
    assert schedule.next_check(0) == 500 * MS
    assert schedule.next_check(500 * MS) == 1000 * MS  # strictly after
    assert schedule.next_check(499 * MS) == 500 * MS
    assert schedule.effective(520 * MS) == 620 * MS
    with pytest.raises(ValueError):
        ReplanSchedule.from_seconds(0.5, 0.0)
    with pytest.raises(ValueError):
        ReplanSchedule.from_seconds(float('nan'), 0.1)


def test_first_grid_stamp():
    assert first_grid_stamp(500 * MS, 20 * MS) == 500 * MS
    assert first_grid_stamp(501 * MS, 20 * MS) == 520 * MS
    assert first_grid_stamp(0, 33 * MS) == 0


def test_nothing_passes_before_the_start_up_answer():
    follower = SyncFollower()
    assert follower.blocked(0)
    assert follower.blocked(20 * MS, 20 * MS)
    assert follower.on_answer(answer(0))
    assert not follower.blocked(0)


def test_a_follower_waits_at_the_hold_time_of_each_check_until_its_answer():
    follower = SyncFollower()
    follower.on_answer(answer(0))
    # The check at 0.5 s: plans from it cannot take effect before 0.6 s.
    assert not follower.blocked(580 * MS)
    assert follower.blocked(600 * MS)
    assert follower.blocked(700 * MS)
    assert follower.on_answer(answer(500))
    assert not follower.blocked(600 * MS)
    assert follower.blocked(1100 * MS)


def test_the_simulator_may_always_publish_the_odometry_a_check_needs():
    """A latency shorter than the odometry period: the first stamp at or after the check
    passes (the planner needs it), the next one waits."""
    follower = SyncFollower()
    follower.on_answer(answer(0, latency_ms=5, next_check_ns=510 * MS))
    assert follower.blocked(520 * MS)  # without the grid: after 515 ms
    assert not follower.blocked(520 * MS, 20 * MS)  # the first odometry after the check
    assert follower.blocked(540 * MS, 20 * MS)


def test_plans_take_effect_in_check_order_at_their_effective_time():
    follower = SyncFollower()
    follower.on_answer(answer(0))
    follower.on_answer(answer(500))
    follower.on_answer(answer(1000, replanned=False))
    assert [a.check_ns for a in follower.peek_due(600 * MS)] == [0, 500 * MS]
    assert [a.check_ns for a in follower.due(600 * MS)] == [0, 500 * MS]
    assert follower.due(600 * MS) == []
    assert follower.due(1099 * MS) == []
    assert [a.replanned for a in follower.due(1100 * MS)] == [False]


def test_repeats_and_old_answers_are_ignored():
    follower = SyncFollower()
    assert follower.on_answer(answer(0))
    assert not follower.on_answer(answer(0))  # a latched one again
    assert follower.on_answer(answer(500))
    assert not follower.on_answer(answer(0))
    assert follower.ignored == 2 and follower.taken == 2


def test_no_more_checks_means_no_more_waiting():
    follower = SyncFollower()
    follower.on_answer(answer(0, next_check_ns=None))
    assert not follower.blocked(10**15)
    assert not follower.on_answer(answer(500))


def test_a_flood_of_answers_is_bounded():
    follower = SyncFollower()
    for k in range(MAX_PENDING + 10):
        follower.on_answer(answer(500 * k))
    assert len(follower.answers) == MAX_PENDING
    assert follower.ignored == 10


def test_giving_up_on_the_planner_stops_every_wait():
    follower = SyncFollower()
    follower.stop_following()
    assert not follower.blocked(0) and not follower.blocked(10**12)


def test_a_stamped_buffer_gives_the_message_of_a_time_not_the_newest():
    buffer: StampedBuffer[str] = StampedBuffer(limit=3)
    buffer.drop_before(500)
    assert not buffer.put(480, 'too early')
    assert buffer.put(520, 'later') and buffer.put(500, 'at the check')
    assert buffer.get(500) == 'at the check'  # though 'later' came first
    assert buffer.first_after(500) == 'later' and buffer.first_after(520) is None
    buffer.drop_before(510)
    assert buffer.get(500) is None and len(buffer) == 1
    assert not buffer.put(505, 'no longer needed')
    assert buffer.put(530, 'b') and buffer.put(540, 'c')
    assert not buffer.put(550, 'over the limit') and len(buffer) == 3


def test_a_periodic_stream_is_complete_at_t_once_the_message_of_t_s_period_came():
    # Scans every 100 ms, stamped on a 30 ms simulator grid: 0, 120, 210, 300...
    stream: PeriodicStream[str] = PeriodicStream(100 * MS, limit=4)
    assert stream.put(0, 'a') and stream.complete(90 * MS) and not stream.complete(100 * MS)
    assert stream.put(120 * MS, 'b')
    # At 150 ms the scan of 100-199 ms came (stamped 120); at 210 the next is awaited.
    assert stream.complete(150 * MS) and stream.complete(199 * MS)
    assert not stream.complete(210 * MS)
    assert stream.put(300 * MS, 'd')  # the scan of 300 came: those before it did
    assert stream.complete(210 * MS) and stream.complete(399 * MS)
    # Taken up to a time, in stamp order, never those after it; none put again.
    assert stream.take(150 * MS) == ['a', 'b'] and len(stream) == 1
    assert not stream.put(120 * MS, 'repeat') and not stream.put(60 * MS, 'old')
    assert not stream.put(300 * MS, 'repeat') and stream.take(299 * MS) == []
    assert stream.take(300 * MS) == ['d'] and len(stream) == 0
    for k in range(4):
        assert stream.put((400 + 100 * k) * MS, str(k))
    assert not stream.put(900 * MS, 'over the limit')
    with pytest.raises(ValueError):
        PeriodicStream(0)


def test_the_answer_reader_refuses_and_counts_a_malformed_message():
    class Logger:
        def __init__(self):
            self.lines = []

        def warning(self, text, throttle_duration_sec):
            self.lines.append((text, throttle_duration_sec))

    logger = Logger()
    reader = AnswerReader(logger, 5.0, 'uav1: ')
    assert reader.read('{"check_ns": ') is None and reader.read('[]') is None
    assert reader.refused == 2
    assert logger.lines[-1] == (
        'uav1: planner/sync message refused (not a JSON object; 2 so far)',
        5.0,
    )
    good = SyncAnswer(0, 0, 0, True, None, 100_000_000, 1, 'start-up')
    assert reader.read(good.to_json()) == good and reader.refused == 2
