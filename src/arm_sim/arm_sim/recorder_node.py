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
disk (:mod:`arm_sim.bagwriter` flushes each) but the summary and metadata.yaml
are missing: :func:`arm_sim.bagtools.recover`
(or ``ros2 run arm_sim recorder --recover DIR``) reads every complete chunk back
and writes a valid bag beside it.

A write that fails (the disk is full, the device is gone) stops the recording, not
the graph: the recorder says so once, with the sim time it reached and what to do,
writes nothing more, tries to finish the bag when it stops, and exits with status 1
(``bringup`` then reports ``recording FAILED``).  What reached the disk is every
chunk finished before the failure: ``--recover`` makes a valid bag of them.
"""

from __future__ import annotations

import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import yaml
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.typesys import Stores, get_typestore

from arm_msgs_py import names
from arm_msgs_py.cdr import header_stamp_ns
from arm_msgs_py.graph_filter import GraphFilter, configuration_stamp
from arm_msgs_py.parse import MessageError
from arm_msgs_py.qos import CONTROL_WRITER, TOPIC_QOS
from arm_msgs_py.ros_params import declare_specs
from arm_msgs_py.spin import run_nodes
from arm_sim.bagtools import main as recover_main
from arm_sim.bagwriter import BagWriter, offered_qos
from arm_sim.msgtypes import message_class, starts_with_stamp
from arm_sim.recorder_params import RECORDER
from arm_sim.recording_start import RecordingStart
from arm_sim.scenario import load_scenario
from arm_sim.stamp_gaps import StampGaps

__all__ = ["RECORD_QOS", "RecorderNode", "main"]

# the recorder's own subscriptions keep everything until it is written
RECORD_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# the configuration and the robot description are latched (transient local): subscribed
# alike, to get the newest one of each publisher even when recording starts after the nodes
RECORD_LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
MATCH_POLL_S = 0.02  # how often the start rule reads the readers' matched writers [s]
WAIT_LOG_S = 10.0  # say once what the start is still waiting for, after this long [s]
DRAIN_QUIET_S = 0.3  # no message for this long [s]: everything queued has been taken


class RecorderNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        p = RECORDER.validate(declare_specs(self, RECORDER.specs))
        topics = p.topics or sorted(names.TOPIC_TYPES)
        out = p.output or time.strftime("bags/run_%Y%m%d_%H%M%S")
        self.path = Path(out)
        if self.path.exists():
            raise ValueError(
                f"output: {self.path} already exists (rosbag2 will not overwrite a bag)"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        # the wall-clock start of the recording (the log times are sim time, from 0)
        custom = {"arm.recorded_at": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        # the graph's namespace: its topics are recorded under their names in the graph
        # (/joint_states is /left/joint_states here), so every bag reads the same way
        custom["arm.namespace"] = self.get_namespace()
        if p.scenario_files:
            scen = load_scenario(*p.scenario_files)
            custom["arm.scenario"] = yaml.safe_dump(scen.document(), sort_keys=True)
        self.writer = BagWriter(
            self.path,
            p.compression,
            max_size=p.max_bag_size,
            max_duration_ns=int(round(p.max_bag_duration * 1e9)),
            custom_data=custom,
        )
        self.connections = {}
        self.counts = dict.fromkeys(topics, 0)
        self.last_ns = 0
        self.closed = False
        self.failed = ""  # why the recording stopped ("": it did not)
        self.last_message_wall = time.monotonic()
        self.cpu_start: float | None = None  # the process's CPU time at the first message
        for topic in topics:
            self.connections[topic] = self.writer.add_connection(
                topic,
                names.TOPIC_TYPES[topic],
                typestore=self.typestore,
                offered_qos_profiles=offered_qos(topic),
            )
        # a bag holds one graph: another's messages (a stray simulator on the domain) are
        # counted, not recorded (arm_msgs_py.graph_filter)
        self.filter = GraphFilter(p.graph_id)
        self.gaps = StampGaps()  # the states the bag misses (said when it is finished)
        self.start = RecordingStart(p.wait_for_publishers)
        self.subs = {}
        for topic in topics:
            if topic != names.JOINT_STATES or self.start.open:
                self._subscribe(topic)
        held = "" if self.start.open else f"; {names.JOINT_STATES} once {self.start.describe()} "
        self.get_logger().info(
            f"recording {len(topics)} topics to {self.path}"
            + (held + "have a publisher" if held else "")
        )
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        self.wait_timer = self.create_timer(WAIT_LOG_S, self._say_waiting, clock=wall)
        # the readers' matched writers, polled until the start is open (then never again:
        # no per-message cost, as event handlers on every reader would add)
        self.match_timer = self.create_timer(MATCH_POLL_S, self._poll_matches, clock=wall)
        self._poll_matches()

    def _subscribe(self, topic: str) -> None:
        msgtype = names.TOPIC_TYPES[topic]
        stamped = starts_with_stamp(self.typestore, msgtype)
        self.subs[topic] = self.create_subscription(
            message_class(msgtype),
            names.local(topic),
            lambda data, topic=topic, stamped=stamped: self._on_message(topic, stamped, data),
            RECORD_LATCHED_QOS if _offers_history(topic) else RECORD_QOS,
            raw=True,
        )

    def _poll_matches(self) -> None:
        if self.start.open:
            self.match_timer.cancel()
            return
        for topic in sorted(self.start.waiting):
            if self.start.matched(topic, self.subs[topic].get_publisher_count()):
                self.match_timer.cancel()
                if names.JOINT_STATES in self.connections:
                    self._subscribe(names.JOINT_STATES)
                    self.get_logger().info(
                        f"every topic of wait_for_publishers has a publisher: recording "
                        f"{names.JOINT_STATES} (the simulator may start)"
                    )
                return

    def _say_waiting(self) -> None:
        self.wait_timer.cancel()
        if not self.start.open:
            self.get_logger().warning(
                f"still no publisher on {self.start.describe()} after {WAIT_LOG_S:g} s: "
                f"{names.JOINT_STATES} is not subscribed to, so a simulator waiting for this "
                "recorder does not start; is every node of the graph running?"
            )

    def drain_pending(self) -> bool:
        """Messages are still coming (taken within the last DRAIN_QUIET_S): when the graph
        stops, :func:`arm_msgs_py.spin.drain` keeps taking them before the bag is closed."""
        return time.monotonic() - self.last_message_wall < DRAIN_QUIET_S

    def _on_message(self, topic: str, stamped: bool, data: bytes) -> None:
        if self.closed:
            return
        self.last_message_wall = time.monotonic()
        if self.cpu_start is None:
            self.cpu_start = time.process_time()
        t, graph = self.last_ns, ""
        if stamped:
            try:
                t = header_stamp_ns(data, topic)
            except MessageError as exc:  # kept, at the time of the last message
                self.get_logger().warning(str(exc), throttle_duration_sec=5.0)
        elif topic == names.CONFIGURATION:  # its stamp is in its text: the change's sim time
            t, graph = configuration_stamp(data, t)
        if not self.filter.keep(topic, data, t if stamped else None, time.monotonic(), graph):
            return
        if stamped and topic != names.DIAGNOSTICS:
            self.last_ns = max(self.last_ns, t)
            if topic == names.JOINT_STATES:
                self.gaps.add(t)
        try:
            self.writer.write(self.connections[topic], t, data)
        except OSError as exc:
            self._fail(exc)
            return
        self.counts[topic] += 1

    def _fail(self, exc: OSError) -> None:
        """Stop recording after a failed write (once): say why, and what is kept."""
        self.closed = True
        self.failed = f"{exc.strerror or exc} (errno {exc.errno})" if exc.errno else str(exc)
        self.get_logger().error(
            f"recording stopped at sim time {self.last_ns * 1e-9:.3f} s: {self.path}: "
            f"{self.failed}; nothing more is written, the graph runs on. The chunks finished "
            f"before this are on disk: free some space, then `ros2 run arm_sim recorder "
            f"--recover {self.path}` makes a valid bag of them"
        )

    def close(self) -> None:
        if self.failed:
            if self.writer is not None:
                writer, self.writer = self.writer, None
                try:
                    writer.close()  # finishing needs space too: it may fail again
                except OSError as exc:
                    self.get_logger().error(f"{self.path}: the bag could not be finished ({exc})")
            raise RuntimeError(f"recording failed: {self.path}: {self.failed}")
        if not self.closed:
            self.closed = True
            try:
                self.writer.close()
            except OSError as exc:  # the summary and metadata.yaml could not be written
                self.failed = str(exc)
                self.writer = None
                self.get_logger().error(
                    f"{self.path}: the bag could not be finished ({exc}): `ros2 run arm_sim "
                    f"recorder --recover {self.path}` makes a valid bag of its chunks"
                )
                raise RuntimeError(f"recording failed: {self.path}: {exc}") from exc
            total = sum(self.counts.values())
            cpu = time.process_time() - (self.cpu_start or time.process_time())
            size = sum(f.stat().st_size for f in self.path.glob("*.mcap"))
            self.get_logger().info(
                f"wrote {total} messages to {self.path}: {size / 2**20:.2f} MiB, "
                f"{cpu:.2f} s of CPU while recording"
                + (
                    f"; {refused} messages of another graph or sender left out "
                    f"(this bag holds graph {self.filter.graph}; by topic: "
                    f"{self.filter.refusals()})"
                    if (refused := self.filter.refused)
                    else ""
                )
            )
            if missing := self.gaps.missing:
                self.get_logger().warning(
                    f"{self.path}: {missing} of {self.gaps.expected} states missing from "
                    f"{names.JOINT_STATES} (gaps in its stamps): the recorder fell behind by "
                    f"more than the writers keep for it ({CONTROL_WRITER.depth} samples a "
                    f"topic), or the simulator dropped publishing batches (its /diagnostics "
                    f"count them); on a busy machine compose the loop (bringup --composed), "
                    f"give the graph more CPU or record fewer topics (-p topics:=[...])"
                )

    def destroy_node(self) -> None:
        try:
            self.close()
        finally:
            super().destroy_node()


def _offers_history(topic: str) -> bool:
    """The topic's writers keep history for late joiners (transient local): the recorder
    asks for it (a volatile writer would not match a transient-local reader)."""
    spec = TOPIC_QOS.get(topic)
    return spec is not None and spec.durability == "transient_local"


def main(args=None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    if argv[:1] == ["--recover"]:
        return recover_main(argv[1:])
    return run_nodes([RecorderNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
