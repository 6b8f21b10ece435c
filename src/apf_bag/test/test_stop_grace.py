"""apf_record's grace after a stop request: it takes what is on its way, and ends once the
topics are quiet (unless a topic was found at the stop), within --stop-grace."""

import time

from apf_bag.record_cli import stop_grace


class FakeRecorder:
    def __init__(self, messages_for: float, topics_at_stop: int = 0) -> None:
        self.recorded_topics = ['/quad/odom']
        self.message_count = 0
        self.failed = None
        self._until = time.monotonic() + messages_for
        self._new_topics = topics_at_stop

    def discover(self) -> None:
        self.recorded_topics += [f'/new{i}' for i in range(self._new_topics)]


class FakeExecutor:
    """One message per spin while the recorder's messages last."""

    def __init__(self, node: FakeRecorder) -> None:
        self.node = node

    def spin_once(self, timeout_sec: float) -> None:
        if time.monotonic() < self.node._until:
            self.node.message_count += 1
            time.sleep(0.001)
        else:
            time.sleep(timeout_sec)


class Context:
    def ok(self) -> bool:
        return True


def grace(node: FakeRecorder, total: float = 2.0, quiet: float = 0.1) -> float:
    return stop_grace(node, FakeExecutor(node), Context(), total, quiet)


def test_quiet_topics_end_the_grace_early():
    node = FakeRecorder(messages_for=0.2)
    took = grace(node)
    assert node.message_count > 10  # what was on its way was taken ...
    assert 0.3 <= took < 1.0  # ... and the grace ended 0.1 s after the last one


def test_messages_that_keep_coming_get_the_whole_grace():
    node = FakeRecorder(messages_for=10.0)
    took = grace(node, total=0.5)
    assert 0.5 <= took < 0.9


def test_a_topic_found_at_the_stop_gets_the_whole_grace():
    node = FakeRecorder(messages_for=0.0, topics_at_stop=1)
    took = grace(node, total=0.6)
    assert 0.6 <= took < 1.0
    assert grace(FakeRecorder(messages_for=0.0), total=0.6) < 0.3  # without it: quiet


def test_the_recorder_gathers_longer_the_more_topics_it_records():
    """A wake-up looks at every topic: 20 ms for a mission's few, longer for a fleet's
    many, and never more than MAX_BATCH_PERIOD."""
    from apf_bag.record_cli import BATCH_PERIOD, MAX_BATCH_PERIOD, batch_period

    assert batch_period(0) == batch_period(16) == BATCH_PERIOD
    assert BATCH_PERIOD < batch_period(120) < batch_period(240) < MAX_BATCH_PERIOD
    assert batch_period(100_000) == MAX_BATCH_PERIOD
