"""The controller node's check of the frames its messages come in (docs/controller.md,
'Frames' under the node): each unexpected frame said once."""

from __future__ import annotations


class FrameCheck:
    """Which frames a topic came in that were not the expected one: each is reported once,
    so a publisher in the wrong frame gives one line, not one per message. A peer sending
    a new frame id with every message gets :attr:`MAX_FRAMES` lines, then silence: the
    set of frames seen stays bounded."""

    MAX_FRAMES = 8

    def __init__(self, topic: str, field: str, expected: str) -> None:
        self.topic, self.field, self.expected = topic, field, expected
        self.seen: set[str] = set()

    def check(self, frame: str) -> str | None:
        """The warning to log for a message in ``frame`` the first time; None otherwise."""
        if frame == self.expected or frame in self.seen or len(self.seen) >= self.MAX_FRAMES:
            return None
        self.seen.add(frame)
        last = len(self.seen) == self.MAX_FRAMES
        return (
            f'{self.topic} has {self.field} {frame[:100]!r}, expected {self.expected!r}: used '
            'as is (map -> odom is taken as the identity; warned once per frame'
            + (f', and this is the last: {self.MAX_FRAMES} frames seen)' if last else ')')
        )
