"""Publishing with the interpreter lock released.

rclpy's ``Publisher.publish`` holds the interpreter lock through the whole call, the DDS
write included, and a write can block: in Fast DDS's asynchronous mode a writer whose
history is full waits for its sending thread (up to the QoS's ``max_blocking_time``). In
a 30-minute soak the composed process's publishing thread spent 75 % of its time inside
``publish`` once the recorder, the bridge and its client kept the machine busy, and the
stepping thread waited for the lock it held: 1-6 % late ticks a minute.

:class:`UnlockedPublisher` wraps an rclpy publisher: a message is serialized under the
lock (CPU only, it never waits) and the bytes go to ``rcl_publish_serialized_message``
through ctypes, which releases the lock for the call (``ctypes.CDLL``), so the other
threads of the process run while the write waits.  The bytes on the wire are those a
``publish`` sends (tested for each type, :data:`SERIALIZERS`): the project's writers
(:mod:`arm_msgs_py.cdr`) for JointState and MarkerArray, rclpy's serializer for the
fixed-layout types (``serialize_message`` appends stray bytes to some messages with empty
sequences).
"""

from __future__ import annotations

import ctypes
import functools

from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from arm_msgs_py.cdr import joint_state_bytes, marker_array_bytes

__all__ = ["SERIALIZERS", "UnlockedPublisher", "loop_publisher", "rcl_library"]

# the message types a loop publisher takes, each with a serializer that makes exactly the
# bytes ``publish`` sends
SERIALIZERS = {
    JointState: joint_state_bytes,
    MarkerArray: marker_array_bytes,
    Clock: serialize_message,
    PoseStamped: serialize_message,
    WrenchStamped: serialize_message,
}


class _Allocator(ctypes.Structure):  # rcutils_allocator_t
    _fields_ = [
        ("allocate", ctypes.c_void_p),
        ("deallocate", ctypes.c_void_p),
        ("reallocate", ctypes.c_void_p),
        ("zero_allocate", ctypes.c_void_p),
        ("state", ctypes.c_void_p),
    ]


class _Serialized(ctypes.Structure):  # rcl_serialized_message_t (rcutils_uint8_array_t)
    _fields_ = [
        ("buffer", ctypes.c_char_p),
        ("buffer_length", ctypes.c_size_t),
        ("buffer_capacity", ctypes.c_size_t),
        ("allocator", _Allocator),
    ]


class _ErrorString(ctypes.Structure):  # rcutils_error_string_t
    _fields_ = [("str", ctypes.c_char * 1024)]  # RCUTILS_ERROR_MESSAGE_MAX_LENGTH


def rcl_library(name: str = "librcl.so") -> str:
    """The path of the library ``name`` (librcl, librcutils) this process has loaded
    (rclpy's), from /proc/self/maps; the bare name if none is found (the loader's search)."""
    try:
        with open("/proc/self/maps") as fh:
            for line in fh:
                path = line.rstrip().rsplit(" ", 1)[-1]
                if path.rsplit("/", 1)[-1].startswith(name):
                    return path
    except OSError:
        pass
    return name


@functools.cache
def _publish_function():
    fn = ctypes.CDLL(rcl_library()).rcl_publish_serialized_message
    fn.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Serialized), ctypes.c_void_p]
    fn.restype = ctypes.c_int
    return fn


def _take_rcl_error() -> str:
    """rcl's error message of the call that just failed, and the error state cleared (as
    rclpy does after each failed call: otherwise the next error warns that it overwrites
    this one)."""
    lib = ctypes.CDLL(rcl_library("librcutils.so"))
    lib.rcutils_get_error_string.restype = _ErrorString
    message = lib.rcutils_get_error_string().str.decode(errors="replace")
    lib.rcutils_reset_error()
    return message


class UnlockedPublisher:
    """An rclpy publisher whose :meth:`publish` releases the interpreter lock while DDS
    writes; every other attribute is the publisher's own."""

    def __init__(self, publisher) -> None:
        if publisher.msg_type not in SERIALIZERS:
            raise ValueError(
                f"{publisher.topic_name}: {publisher.msg_type.__name__} has no exact "
                f"serializer here; the loop publishes {sorted(t.__name__ for t in SERIALIZERS)}"
            )
        self.publisher = publisher
        self.msg_type = publisher.msg_type
        self._serialize = SERIALIZERS[publisher.msg_type]
        self._call = _publish_function()

    def publish(self, msg) -> None:
        """Publish ``msg`` (a message of the publisher's type, or its serialized bytes)."""
        if isinstance(msg, self.msg_type):
            data = self._serialize(msg)
        elif isinstance(msg, bytes):
            data = msg
        else:
            raise TypeError(f"expected {self.msg_type.__name__} or bytes, got {type(msg).__name__}")
        out = _Serialized(data, len(data), len(data))
        handle = self.publisher.handle
        with handle:  # not destroyed during the call (as rclpy's publish)
            ret = self._call(handle.pointer, ctypes.byref(out), None)
        if ret != 0:  # rcl's return codes: 1 error, 300 publisher invalid, ...
            raise RuntimeError(
                f"{self.publisher.topic_name}: rcl_publish_serialized_message failed "
                f"(rcl_ret_t {ret}): {_take_rcl_error()}"
            )

    def __getattr__(self, name: str):
        return getattr(self.publisher, name)


def loop_publisher(node, msg_type, topic: str, qos=None) -> UnlockedPublisher:
    """``node``'s publisher of a loop topic (named as in the root namespace: ``/joint_states``,
    relative in the node's), with the topic's QoS (:data:`arm_msgs_py.ros_qos.TOPIC_QOS`)
    unless ``qos`` is given, that publishes with the interpreter lock released."""
    from arm_msgs_py import names
    from arm_msgs_py.ros_qos import TOPIC_QOS

    qos = TOPIC_QOS[topic] if qos is None else qos
    return UnlockedPublisher(node.create_publisher(msg_type, names.local(topic), qos))
