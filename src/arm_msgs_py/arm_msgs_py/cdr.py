"""Reading the per-tick messages straight from their serialized (CDR) bytes (pure).

A node that subscribes raw gets the bytes DDS delivered; building the rclpy
message from them (Header, Time, lists of strings, arrays) costs several
times what the node then does with it.  These readers decode the few types the
control loop reads — sensor_msgs/JointState and trajectory_msgs/JointTrajectory
— into light objects with the same field names, which the validating parsers
of :mod:`arm_msgs_py.parse` read exactly as they read a message.  Doubles are
numpy views of the bytes (no copy); the parsers copy what they keep.

CDR (XCDR1, the encoding rmw_fastrtps uses): 4 bytes of encapsulation (byte
1: 1 little endian, 0 big endian), then the fields in order, each primitive
aligned to its size relative to the byte after the encapsulation; a string is
a uint32 length (with its NUL) and the bytes; a sequence is a uint32 count and
the elements.  Anything short, misaligned or out of range is a MessageError.
"""

from __future__ import annotations

import struct

import numpy as np

from arm_msgs_py.names import JOINT_STATES, SETPOINT
from arm_msgs_py.parse import MessageError

__all__ = [
    "header_frame_id",
    "header_stamp_ns",
    "joint_state_bytes",
    "FrozenMarker",
    "marker_array_bytes",
    "read_joint_state",
    "read_joint_trajectory",
    "read_string",
]

_LE = (struct.Struct("<I"), struct.Struct("<iI"), np.dtype("<f8"))
_BE = (struct.Struct(">I"), struct.Struct(">iI"), np.dtype(">f8"))


class Stamp:
    __slots__ = ("nanosec", "sec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class Header:
    __slots__ = ("frame_id", "stamp")

    def __init__(self, stamp: Stamp, frame_id: str) -> None:
        self.stamp, self.frame_id = stamp, frame_id


class JointStateView:
    """sensor_msgs/JointState fields: header, name, position, velocity, effort."""

    __slots__ = ("effort", "header", "name", "position", "velocity")


class TrajectoryPointView:
    """trajectory_msgs/JointTrajectoryPoint fields."""

    __slots__ = ("accelerations", "effort", "positions", "time_from_start", "velocities")


class JointTrajectoryView:
    """trajectory_msgs/JointTrajectory fields: header, joint_names, points."""

    __slots__ = ("header", "joint_names", "points")


class _Reader:
    __slots__ = ("data", "f8", "pos", "sec_nsec", "u32")

    def __init__(self, data: bytes, topic: str, what: str = "a CDR message") -> None:
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise MessageError(f"{topic}: not {what} ({len(data)} bytes)")
        self.data = data
        self.u32, self.sec_nsec, self.f8 = _LE if data[1] == 1 else _BE
        self.pos = 4  # absolute; alignment is relative to 4

    def _align(self, n: int) -> None:
        self.pos += -(self.pos - 4) & (n - 1)

    def uint32(self) -> int:
        self._align(4)
        (v,) = self.u32.unpack_from(self.data, self.pos)
        self.pos += 4
        return v

    def time(self) -> Stamp:
        self._align(4)
        sec, nsec = self.sec_nsec.unpack_from(self.data, self.pos)
        self.pos += 8
        return Stamp(sec, nsec)

    def string(self) -> str:
        n = self.uint32()
        start = self.pos
        end = start + n
        if n == 0 or end > len(self.data) or self.data[end - 1] != 0:
            raise ValueError("bad string")
        self.pos = end
        return self.data[start : end - 1].decode("utf-8")

    def count(self) -> int:
        """A sequence length (no sequence can hold more elements than there are bytes)."""
        n = self.uint32()
        if n > len(self.data):
            raise ValueError("bad sequence length")
        return n

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.count())]

    def doubles(self) -> np.ndarray:
        count = self.uint32()
        if count:
            self._align(8)
        arr = np.frombuffer(self.data, dtype=self.f8, count=count, offset=self.pos)
        self.pos += 8 * count
        return arr

    def stamp(self) -> Stamp:
        """A point in time (a header's stamp, /clock): ``sec >= 0``, ``nanosec < 1e9``, as
        rclpy's Time requires (a negative one raises inside rclpy's own callbacks)."""
        t = self.time()
        if t.sec < 0 or not 0 <= t.nanosec < 1_000_000_000:
            raise ValueError(f"bad stamp {t.sec} s {t.nanosec} ns")
        return t

    def header(self) -> Header:
        stamp = self.stamp()
        return Header(stamp, self.string())


def header_stamp_ns(data: bytes, topic: str = JOINT_STATES) -> int:
    """The stamp [ns] of a serialized message whose first field is a
    builtin_interfaces/Time (a std_msgs/Header's stamp: JointState, PoseStamped,
    JointTrajectory, ...; or rosgraph_msgs/Clock's clock), without decoding the rest."""
    what = "a CDR message with a header"
    r = _Reader(data, topic, what)
    if len(data) < 12:
        raise MessageError(f"{topic}: not {what} ({len(data)} bytes)")
    try:
        stamp = r.stamp()
    except ValueError as exc:
        raise MessageError(f"{topic}: {exc}") from exc
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def header_frame_id(data: bytes) -> str:
    """The ``header.frame_id`` of a serialized message that starts with a std_msgs/Header
    (the graph's identity in a state or a command), without decoding the rest; "" if the
    bytes are too short to hold one (the full reader says what is wrong)."""
    if len(data) < 16:
        return ""
    (length,) = struct.unpack_from("<I" if data[1] & 1 else ">I", data, 12)
    if length < 1 or len(data) < 16 + length:
        return ""
    return data[16 : 16 + length - 1].decode("utf-8", "replace")


def read_string(data: bytes, topic: str) -> str:
    """The text of a serialized std_msgs/String (MessageError if it is not one)."""
    return _read(data, topic, "std_msgs/String", _Reader.string)


def _read(data: bytes, topic: str, type_name: str, fields):
    """``fields(reader)`` decoded from ``data``; any malformation is a MessageError."""
    r = _Reader(data, topic)
    try:
        return fields(r)
    except (struct.error, ValueError, UnicodeDecodeError) as exc:
        raise MessageError(f"{topic}: malformed {type_name} ({len(data)} bytes): {exc}") from exc


def _joint_state(r: _Reader) -> JointStateView:
    msg = JointStateView()
    msg.header = r.header()
    msg.name = r.strings()
    msg.position = r.doubles()
    msg.velocity = r.doubles()
    msg.effort = r.doubles()
    return msg


def _joint_trajectory(r: _Reader) -> JointTrajectoryView:
    msg = JointTrajectoryView()
    msg.header = r.header()
    msg.joint_names = r.strings()
    points = []
    for _ in range(r.count()):
        pt = TrajectoryPointView()
        pt.positions = r.doubles()
        pt.velocities = r.doubles()
        pt.accelerations = r.doubles()
        pt.effort = r.doubles()
        pt.time_from_start = r.time()
        points.append(pt)
    msg.points = points
    return msg


def read_joint_state(data: bytes, topic: str = JOINT_STATES) -> JointStateView:
    """The fields of a serialized sensor_msgs/JointState (MessageError if malformed)."""
    return _read(data, topic, "JointState", _joint_state)


def read_joint_trajectory(data: bytes, topic: str = SETPOINT) -> JointTrajectoryView:
    """The fields of a serialized trajectory_msgs/JointTrajectory (MessageError if malformed)."""
    return _read(data, topic, "JointTrajectory", _joint_trajectory)


# ------------------------------------------------------------------ writing
class _Writer:
    """Little-endian XCDR1, the bytes rclpy's serializer makes, built in Python: unlike a
    ``publish`` of an rclpy message (converted in C with the interpreter lock held), this
    work can be interrupted by a thread that needs the lock (a real-time stepping thread)."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")

    def _align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b"\x00" * pad

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", v)

    def i32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<i", v)

    def boolean(self, v: bool) -> None:
        self.buf.append(1 if v else 0)

    def string(self, s: str) -> None:
        raw = s.encode()
        self.u32(len(raw) + 1)
        self.buf += raw + b"\x00"

    def f64s(self, values) -> None:
        self._align(8)
        self.buf += np.asarray(values, dtype="<f8").tobytes()

    def f32s(self, values) -> None:
        self._align(4)
        self.buf += np.asarray(values, dtype="<f4").tobytes()

    def time(self, sec: int, nanosec: int) -> None:
        self._align(4)
        self.buf += struct.pack("<iI", sec, nanosec)

    def header(self, h) -> None:
        self.time(h.stamp.sec, h.stamp.nanosec)
        self.string(h.frame_id)


def _write_marker(w: _Writer, m) -> None:
    w.header(m.header)
    w.string(m.ns)
    w.i32(m.id)
    w.i32(m.type)
    w.i32(m.action)
    p, o, s, c = m.pose.position, m.pose.orientation, m.scale, m.color
    w.f64s((p.x, p.y, p.z, o.x, o.y, o.z, o.w, s.x, s.y, s.z))
    w.f32s((c.r, c.g, c.b, c.a))
    w.time(m.lifetime.sec, m.lifetime.nanosec)
    w.boolean(m.frame_locked)
    points = m.points
    w.u32(len(points))
    if isinstance(points, np.ndarray):  # (k, 3) [m] (arm_msgs_py.convert.MarkersFiller)
        if len(points):
            w.f64s(points)
    elif points:
        w.f64s([(q.x, q.y, q.z) for q in points])
    w.u32(len(m.colors))
    if m.colors:
        w.f32s([(q.r, q.g, q.b, q.a) for q in m.colors])
    w.string(m.texture_resource)
    w.header(m.texture.header)
    w.string(m.texture.format)
    w.u32(len(m.texture.data))
    w.buf += bytes(m.texture.data)
    w.u32(len(m.uv_coordinates))
    if m.uv_coordinates:
        w.f32s([(q.u, q.v) for q in m.uv_coordinates])
    w.string(m.text)
    w.string(m.mesh_resource)
    w.string(m.mesh_file.filename)
    w.u32(len(m.mesh_file.data))
    w.buf += bytes(m.mesh_file.data)
    w.boolean(m.mesh_use_embedded_materials)


class FrozenMarker:
    """A marker that changes only its stamp (a static world's obstacles): its bytes after
    the stamp are written once for each of the two alignments it can start at, and copied
    from then on by :func:`marker_array_bytes`."""

    __slots__ = ("marker", "_tails")

    def __init__(self, marker) -> None:
        self.marker = marker
        self._tails: dict[int, bytes] = {}

    def write(self, w: _Writer) -> None:
        w._align(4)
        k = (len(w.buf) - 4) % 8  # where the marker starts, modulo the widest alignment
        tail = self._tails.get(k)
        if tail is None:
            tmp = _Writer()
            tmp.buf += b"\x00" * k
            _write_marker(tmp, self.marker)
            tail = self._tails[k] = bytes(tmp.buf[4 + k + 8 :])  # after the stamp
        stamp = self.marker.header.stamp
        w.time(stamp.sec, stamp.nanosec)
        w.buf += tail


def marker_array_bytes(msg) -> bytes:
    """The CDR of a visualization_msgs/MarkerArray (any object with its fields; a marker
    may be a :class:`FrozenMarker`), as ``rclpy.serialization.serialize_message`` makes it
    (tested byte for byte)."""
    w = _Writer()
    w.u32(len(msg.markers))
    for m in msg.markers:
        if isinstance(m, FrozenMarker):
            m.write(w)
        else:
            _write_marker(w, m)
    return bytes(w.buf)


def joint_state_bytes(msg) -> bytes:
    """The CDR of a sensor_msgs/JointState (any object with its fields), byte for byte what
    a ``publish`` of it sends (tested; ``serialize_message`` appends 8 stray bytes to one
    whose position and velocity are empty, which a bag reader refuses)."""
    w = _Writer()
    w.header(msg.header)
    w.u32(len(msg.name))
    for name in msg.name:
        w.string(name)
    for values in (msg.position, msg.velocity, msg.effort):
        w.u32(len(values))
        if len(values):
            w.f64s(values)
    return bytes(w.buf)
