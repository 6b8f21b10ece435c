"""A ``visualization_msgs/MarkerArray`` read from its CDR bytes, for the fields a world's
obstacles are made of, without building rclpy's Python message.

rclpy converts a taken MarkerArray into nested Python objects (a header, a pose, a
colour, a texture, a mesh file, ... per marker), which costs more than what a node does
with a fleet's world every period (docs/mission.md, 'A fleet's cost'). A node that
subscribes raw reads each marker here into a :class:`MarkerView`: the header's stamp and
frame, ``ns``, ``id``, ``type``, ``action``, the pose's position, ``scale``, ``points``
and ``text``, with the same attribute names and the same numbers (to the bit) as the
message, so :func:`apf_world.markers.world_obstacles` and the other readers of markers
take either. Bytes that are no MarkerArray's (short, a length past the end, an unknown
encapsulation) raise :class:`MarkerDecodeError`.

The layout is the Marker of ROS 2 Jazzy in XCDR1 (as Fast DDS writes it; each primitive
aligned to its size from the start of the payload), checked against rclpy's own
serialization by the tests.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

ENCAPSULATIONS = {b'\x00\x01': '<', b'\x00\x00': '>'}  # CDR little / big endian
MAX_ELEMENTS = 1 << 24  # a sequence longer than this is no world's


class MarkerDecodeError(ValueError):
    """Bytes that are not a MarkerArray's CDR."""


@dataclass(slots=True)
class Vector:
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@dataclass(slots=True)
class Stamp:
    sec: int = 0
    nanosec: int = 0


@dataclass(slots=True)
class Header:
    stamp: Stamp = field(default_factory=Stamp)
    frame_id: str = ''


@dataclass(slots=True)
class Pose:
    position: Vector = field(default_factory=Vector)


@dataclass(slots=True)
class MarkerView:
    """The fields of a Marker that describe an obstacle, as the message names them."""

    header: Header
    ns: str
    id: int
    type: int
    action: int
    pose: Pose
    scale: Vector
    points: list[Vector]
    text: str


@dataclass(slots=True)
class MarkerArrayView:
    markers: list[MarkerView]


@dataclass(frozen=True, slots=True)
class MarkerLayout:
    """Where a marker's numbers that move are in its message's bytes (byte offsets from
    the start): its stamp (sec, nanosec), its pose's position (x, y, z) and its points
    (``points`` of them, x, y, z each). Any other byte of the marker changed makes it
    another marker; these change only its stamp and geometry."""

    stamp_at: int
    position_at: int
    points_at: int
    points: int


class _Reader:
    """A cursor over CDR bytes: each read aligned to its size from the payload's start."""

    def __init__(self, data: bytes) -> None:
        order = ENCAPSULATIONS.get(bytes(data[:2]))
        if order is None or len(data) < 8:
            raise MarkerDecodeError('not CDR (no known encapsulation header)')
        self.data = data
        self.pos = 4
        self.unread: list[tuple[int, int]] | None = None  # where asked: the bytes skipped
        self.u32 = struct.Struct(order + 'I')
        self.i32 = struct.Struct(order + 'i')
        self.i32x3 = struct.Struct(order + 'iii')
        self.f64x3 = struct.Struct(order + 'ddd')

    def _at(self, size: int, align: int) -> int:
        pad = -(self.pos - 4) % align
        if pad and self.unread is not None:
            self.unread.append((self.pos, self.pos + pad))
        self.pos += pad
        at = self.pos
        self.pos += size
        if self.pos > len(self.data):
            raise MarkerDecodeError(f'truncated at byte {at}')
        return at

    def unpack(self, fmt: struct.Struct, align: int) -> tuple:
        return fmt.unpack_from(self.data, self._at(fmt.size, align))

    def count(self) -> int:
        (n,) = self.unpack(self.u32, 4)
        if n > MAX_ELEMENTS:
            raise MarkerDecodeError(f'a sequence of {n} elements')
        return n

    def string(self) -> str:
        n = self.count()
        if n == 0:
            return ''
        at = self._at(n, 1)
        raw = bytes(self.data[at : at + n - 1])  # without its NUL
        try:
            return raw.decode('utf-8')
        except UnicodeDecodeError:
            raise MarkerDecodeError(f'a string that is not UTF-8 at byte {at}') from None

    def skip(self, size: int, align: int, count: int) -> None:
        if count:
            self._at(0, align)
            at = self._at(size * count, 1)
            if self.unread is not None:
                self.unread.append((at, self.pos))

    def header(self) -> Header:
        sec, nanosec = self.unpack(self.i32, 4)[0], self.unpack(self.u32, 4)[0]
        return Header(Stamp(sec, nanosec), self.string())


def read_marker_array(
    data: bytes,
    layouts: list[MarkerLayout] | None = None,
    unread: list[tuple[int, int]] | None = None,
) -> MarkerArrayView:
    """The markers of a MarkerArray's CDR bytes (module docstring); raises
    :class:`MarkerDecodeError` for bytes that are not one. ``layouts``: a list to which
    each marker's :class:`MarkerLayout` is appended; ``unread``: one to which the byte
    ranges (start, end) are appended whose contents the view does not depend on (the
    alignment's padding, the orientation, the colours, the lifetime, the texture's and
    the mesh's data, ...)."""
    r = _Reader(data)
    r.unread = unread
    markers = []
    for _ in range(r.count()):
        stamp_at = r.pos + (-(r.pos - 4) % 4)
        header = r.header()
        ns = r.string()
        marker_id, kind, action = r.unpack(r.i32x3, 4)
        position_at = r.pos + (-(r.pos - 4) % 8)
        position = Vector(*r.unpack(r.f64x3, 8))
        r.skip(8, 8, 4)  # orientation
        scale = Vector(*r.unpack(r.f64x3, 8))
        r.skip(4, 4, 4)  # color rgba
        r.skip(4, 4, 2)  # lifetime
        r.skip(1, 1, 1)  # frame_locked
        count = r.count()
        points_at = r.pos + (-(r.pos - 4) % 8)
        points = [Vector(*r.unpack(r.f64x3, 8)) for _ in range(count)]
        r.skip(4, 4, 4 * r.count())  # colors
        r.string()  # texture_resource
        r.header()  # texture: header, format, data
        r.string()
        r.skip(1, 1, r.count())
        r.skip(4, 4, 2 * r.count())  # uv_coordinates
        text = r.string()
        r.string()  # mesh_resource
        r.string()  # mesh_file: filename, data
        r.skip(1, 1, r.count())
        r.skip(1, 1, 1)  # mesh_use_embedded_materials
        markers.append(
            MarkerView(header, ns, marker_id, kind, action, Pose(position), scale, points, text)
        )
        if layouts is not None:
            layouts.append(MarkerLayout(stamp_at, position_at, points_at, count))
    return MarkerArrayView(markers)
