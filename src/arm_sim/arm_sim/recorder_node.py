"""The recorder node: every arm topic to a rosbag2 directory (metadata.yaml + .mcap).

    ros2 run arm_sim recorder --ros-args -p output:=bags/my_run [-p topics:="[/joint_states]"]

Messages are stored exactly as they arrived (raw CDR bytes, no re-serialisation)
with ``ros2msg`` schemas from the Jazzy type store and each channel's offered
QoS profile, through the rosbags rosbag2 writer (MCAP storage, ros2 profile).
Log times are simulation time: the message's own header stamp (or the clock
value of /clock); a message without a stamp (MarkerArray) gets the latest sim
time seen.  A lockstep recording is therefore deterministic.

The writer closes a chunk every ~1 MiB and the recorder flushes it to disk at
once.  On SIGINT or SIGTERM the bag is finished (summary, footer,
metadata.yaml): complete and valid.  After SIGKILL the finished chunks are on
disk but the summary and metadata.yaml are missing: :func:`arm_sim.bagtools.recover`
(or ``ros2 run arm_sim recorder --recover DIR``) reads every complete chunk back
and writes a valid bag beside it.
"""

from __future__ import annotations

import struct
import sys
import time
from pathlib import Path

import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from arm_msgs_py import names
from arm_msgs_py.params import declare_specs
from arm_msgs_py.paramspec import ParamSpec
from arm_msgs_py.qos import TOPIC_QOS
from arm_msgs_py.spin import run_nodes
from arm_sim.scenario import load_scenario, merge_scenarios

__all__ = ["RECORDER_PARAMS", "RecorderNode", "main", "stamp_ns"]

RECORDER_PARAMS = (
    ParamSpec(
        "output",
        "string",
        "",
        "bag directory to create (must not exist); '' = bags/run_<date>_<time>",
        read_only=True,
    ),
    ParamSpec(
        "topics",
        "string_array",
        [],
        f"topics to record; [] = all of {sorted(names.TOPIC_TYPES)}",
        read_only=True,
    ),
    ParamSpec(
        "scenario_files",
        "string_array",
        [],
        "scenario parameter files of the run, merged into the bag's metadata (custom_data arm.scenario) "
        "so that analysis knows the arm, obstacles and gains",
        read_only=True,
    ),
)

# the recorder's own subscriptions keep everything until it is written
RECORD_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
_UNSTAMPED = {"visualization_msgs/msg/MarkerArray"}


def stamp_ns(data: bytes) -> int:
    """The header stamp (or Clock.clock) of a CDR message: the first field, a
    builtin_interfaces/Time, right after the 4-byte encapsulation header."""
    little = data[1] == 1
    sec, nsec = struct.unpack("<iI" if little else ">iI", data[4:12])
    return sec * 1_000_000_000 + nsec


def _rosbags_qos(profile: QoSProfile) -> Qos:
    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory.KEEP_LAST
        if profile.history == HistoryPolicy.KEEP_LAST
        else QosHistory.KEEP_ALL,
        depth=int(profile.depth),
        reliability=QosReliability.RELIABLE
        if profile.reliability == ReliabilityPolicy.RELIABLE
        else QosReliability.BEST_EFFORT,
        durability=QosDurability.VOLATILE
        if profile.durability == DurabilityPolicy.VOLATILE
        else QosDurability.TRANSIENT_LOCAL,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


def open_writer(path: Path) -> Writer:
    """A rosbag2 (v9, MCAP) writer whose finished chunks are flushed to disk at once."""
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    storage = writer.storage
    close_chunk = storage.close_chunk

    def close_and_flush() -> None:
        close_chunk()
        storage.bio.flush()

    storage.close_chunk = close_and_flush
    return writer


class RecorderNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        p = declare_specs(self, RECORDER_PARAMS)
        topics = p["topics"] or sorted(names.TOPIC_TYPES)
        unknown = [t for t in topics if t not in names.TOPIC_TYPES]
        if unknown:
            raise ValueError(f"topics: unknown {unknown}; known: {sorted(names.TOPIC_TYPES)}")
        out = p["output"] or time.strftime("bags/run_%Y%m%d_%H%M%S")
        self.path = Path(out)
        if self.path.exists():
            raise ValueError(
                f"output: {self.path} already exists (rosbag2 will not overwrite a bag)"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = open_writer(self.path)
        if p["scenario_files"]:
            scen: dict = {}
            for f in p["scenario_files"]:
                scen = merge_scenarios(scen, load_scenario(f))
            self.writer.set_custom_data("arm.scenario", yaml.safe_dump(scen, sort_keys=True))
        self.connections = {}
        self.counts = dict.fromkeys(topics, 0)
        self.last_ns = 0
        self.closed = False
        for topic in topics:
            msgtype = names.TOPIC_TYPES[topic]
            qos = TOPIC_QOS[topic]
            conn = self.writer.add_connection(
                topic, msgtype, typestore=self.typestore, offered_qos_profiles=[_rosbags_qos(qos)]
            )
            self.connections[topic] = conn
            stamped = msgtype not in _UNSTAMPED
            self.create_subscription(
                _message_class(msgtype),
                topic,
                lambda data, topic=topic, stamped=stamped: self._on_message(topic, stamped, data),
                RECORD_QOS,
                raw=True,
            )
        self.get_logger().info(f"recording {len(topics)} topics to {self.path}")

    def _on_message(self, topic: str, stamped: bool, data: bytes) -> None:
        if self.closed:
            return
        t = stamp_ns(data) if stamped else self.last_ns
        if stamped and topic != names.DIAGNOSTICS:
            self.last_ns = max(self.last_ns, t)
        self.writer.write(self.connections[topic], t, data)
        self.counts[topic] += 1

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.writer.close()
            total = sum(self.counts.values())
            self.get_logger().info(f"wrote {total} messages to {self.path}")

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def _message_class(msgtype: str):
    import importlib

    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def main(args=None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    if argv[:1] == ["--recover"]:
        from arm_sim.bagtools import main as recover_main

        return recover_main(argv[1:])
    return run_nodes([RecorderNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
