"""The transport floor: rclpy rings with the graph's messages and no computation.

    python bench/ring.py [--hops 2] [--ticks 3000] [--in-process]
    python bench/ring.py --shaped [--ticks 3000] [--in-process]

Bare ring: process 0 publishes a JointState "state" on /ring/0; each process i
relays what it receives on /ring/i to /ring/(i+1) % hops as the same message
type; when the message comes back to process 0, the next tick starts.

Shaped ring (``--shaped``): the lockstep graph's topics, types, QoS and fan-out,
with nothing computed: a "simulator" publishes /joint_states and /arm/ee_pose
(and /clock every 10 ticks) and waits for /arm/joint_commands; a "controller"
answers each state with a command and then /arm/task_errors; a "trajectory"
publishes /arm/setpoint 20 ticks ahead in bursts of 10, woken by /clock as the
trajectory node is; a "recorder" subscribes raw to all of them, as the real
one does.  The messages are filled in place as the nodes do.  This is the
floor the graph is measured against.

Prints ticks/s as JSON.  Same executor (EventsExecutor, spun with a timeout)
as the arm nodes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from arm_msgs_py import names
from arm_msgs_py.cdr import header_stamp_ns
from arm_msgs_py.convert import (
    ClockFiller,
    JointStateFiller,
    PoseFiller,
    SetpointFiller,
    TaskErrorsFiller,
)
from arm_msgs_py.reference import Reference
from arm_msgs_py.ros_qos import CLOCK_QOS, CONTROL_QOS, LATEST_QOS
from arm_msgs_py.spin import StopFlag, make_executor
from arm_sim.recorder_node import RECORD_QOS

JOINTS = ["joint1", "joint2", "joint3"]
DT_NS = 1_000_000


class ShapedSim(Node):
    """The simulator's message pattern: state, pose, clock; the next tick on the command."""

    def __init__(self, ticks: int) -> None:
        super().__init__("shaped_sim")
        self.ticks = ticks
        self.pub = self.create_publisher(JointState, names.JOINT_STATES, CONTROL_QOS)
        self.pub_pose = self.create_publisher(PoseStamped, names.EE_POSE, CONTROL_QOS)
        self.pub_clock = self.create_publisher(Clock, names.CLOCK, CLOCK_QOS)
        self.create_subscription(JointState, names.COMMANDS, self.on_command, CONTROL_QOS)
        self.state, self.pose, self.clock = JointStateFiller(JOINTS), PoseFiller(), ClockFiller()
        self.q = [0.1, 0.2, 0.3]
        self.count = 0
        self.done = False

    def publish(self) -> None:
        ns = self.count * DT_NS
        self.pub.publish(self.state.fill(ns, self.q, self.q, self.q))
        if self.count % 10 == 0:
            self.pub_clock.publish(self.clock.fill(ns))
        self.pub_pose.publish(self.pose.fill(ns, (0.1, 1.0, 0.0), (0.0, 0.0, 0.8415, 0.5403)))

    def on_command(self, msg: JointState) -> None:
        self.count += 1
        if self.count >= self.ticks:
            self.done = True
            return
        self.publish()

    def start(self) -> None:
        self.publish()


class ShapedController(Node):
    """Answers the newest state with a command, then the task errors (q5: 6 rows)."""

    def __init__(self) -> None:
        super().__init__("shaped_controller")
        self.pub = self.create_publisher(JointState, names.COMMANDS, CONTROL_QOS)
        self.pub_err = self.create_publisher(JointState, names.TASK_ERRORS, CONTROL_QOS)
        self.create_subscription(JointState, names.JOINT_STATES, self.on_state, LATEST_QOS)
        self.create_subscription(JointTrajectory, names.SETPOINT, self.on_setpoint, CONTROL_QOS)
        self.cmd = JointStateFiller(JOINTS, ("effort",))
        levels = [("obstacle", ["obstacle1"]), ("operational", ["x", "y"]), ("posture", JOINTS)]
        self.err = TaskErrorsFiller(levels)
        self.zeros = [0.0] * 6

    def on_setpoint(self, msg: JointTrajectory) -> None:
        pass

    def on_state(self, msg: JointState) -> None:
        stamp = msg.header.stamp
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        self.pub.publish(self.cmd.fill(ns, effort=msg.position))
        self.pub_err.publish(self.err.fill(ns, self.zeros, self.zeros, self.zeros))


class ShapedTrajectory(Node):
    """Woken by /clock (raw, stamp only); keeps setpoints 20 ticks ahead, in bursts."""

    def __init__(self) -> None:
        super().__init__("shaped_trajectory")
        self.pub = self.create_publisher(JointTrajectory, names.SETPOINT, CONTROL_QOS)
        self.create_subscription(Clock, names.CLOCK, self.on_clock, CLOCK_QOS, raw=True)
        self.sp = SetpointFiller(["x", "y"])
        z = [0.0, 0.0]
        self.ref = Reference(("x", "y"), np.array(z), np.array(z), np.array(z))
        self.published = -1

    def on_clock(self, data: bytes) -> None:
        ns = header_stamp_ns(data)
        k = max(ns, self.published + DT_NS)
        while k <= ns + 20 * DT_NS:
            self.pub.publish(self.sp.fill(k, self.ref))
            k += DT_NS
        self.published = k - DT_NS


class ShapedRecorder(Node):
    """Raw subscriptions to every topic of the graph, kept and dropped."""

    TOPICS = (
        (JointState, names.JOINT_STATES),
        (JointState, names.COMMANDS),
        (JointState, names.TASK_ERRORS),
        (JointTrajectory, names.SETPOINT),
        (PoseStamped, names.EE_POSE),
        (Clock, names.CLOCK),
    )

    def __init__(self) -> None:
        super().__init__("shaped_recorder")
        self.count = 0
        for kind, topic in self.TOPICS:
            self.create_subscription(kind, topic, self.on_msg, RECORD_QOS, raw=True)

    def on_msg(self, data: bytes) -> None:
        self.count += 1


SHAPED_MEMBERS = {1: ShapedController, 2: ShapedTrajectory, 3: ShapedRecorder}


class RingNode(Node):
    def __init__(self, index: int, hops: int, ticks: int) -> None:
        super().__init__(f"ring{index}")
        self.index, self.hops, self.ticks = index, hops, ticks
        self.pub = self.create_publisher(JointState, f"/ring/hop{(index + 1) % hops}", CONTROL_QOS)
        self.create_subscription(JointState, f"/ring/hop{index}", self.on_msg, CONTROL_QOS)
        self.count = 0
        self.t0 = None
        self.done = False

    def make(self, k: int) -> JointState:
        msg = JointState()
        msg.header.stamp.sec = k
        msg.name = ["joint1", "joint2", "joint3"]
        msg.position = [0.1 * k, 0.2, 0.3]
        msg.velocity = [0.0, 0.1, 0.2]
        msg.effort = [1.0, 2.0, 3.0]
        return msg

    def on_msg(self, msg: JointState) -> None:
        if self.index != 0:
            out = self.make(msg.header.stamp.sec)
            self.pub.publish(out)
            return
        self.count += 1
        if self.count >= self.ticks:
            self.done = True
            return
        self.pub.publish(self.make(self.count))

    def start(self) -> None:
        self.t0 = time.perf_counter()
        self.pub.publish(self.make(0))


def run_member(index: int, hops: int, ticks: int, shaped: bool = False) -> None:
    flag = StopFlag()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = SHAPED_MEMBERS[index]() if shaped else RingNode(index, hops, ticks)
    ex = make_executor("events")
    ex.add_node(node)
    try:
        while rclpy.ok() and not flag.stop:
            ex.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def measure(hops: int, ticks: int, in_process: bool, shaped: bool = False) -> float:
    """Ticks per second of the ring (the first 10% are warm-up)."""
    procs = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    if shaped:
        hops = 1 + len(SHAPED_MEMBERS)
        nodes = [ShapedSim(ticks)]
    else:
        nodes = [RingNode(0, hops, ticks)]
    if in_process:
        if shaped:
            nodes += [cls() for cls in SHAPED_MEMBERS.values()]
        else:
            nodes += [RingNode(i, hops, ticks) for i in range(1, hops)]
    else:
        for i in range(1, hops):
            cmd = [sys.executable, __file__, "--member", str(i), "--hops", str(hops)]
            procs.append(subprocess.Popen(cmd + (["--shaped"] if shaped else [])))
    ex = make_executor("events")
    for n in nodes:
        ex.add_node(n)
    head = nodes[0]
    try:
        deadline = time.monotonic() + 20
        want = 2 if shaped else 1  # the state's subscribers: controller, recorder
        while head.pub.get_subscription_count() < want and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if shaped:  # the trajectory and the recorder on /clock
            while head.pub_clock.get_subscription_count() < 2 and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
        for _ in range(20):  # let discovery settle both ways
            ex.spin_once(timeout_sec=0.01)
        head.start()
        warm = max(1, ticks // 10)
        t_warm = None
        deadline = time.monotonic() + 120
        while not head.done and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            if t_warm is None and head.count >= warm:
                t_warm = time.perf_counter()
        elapsed = time.perf_counter() - t_warm
        return (head.count - warm) / elapsed
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        for p in procs:
            p.send_signal(2)
        for p in procs:
            p.wait(timeout=10)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--hops", type=int, default=2)
    parser.add_argument("--ticks", type=int, default=3000)
    parser.add_argument("--in-process", action="store_true")
    parser.add_argument("--shaped", action="store_true", help="the graph's topics and fan-out")
    parser.add_argument("--member", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.member is not None:
        run_member(args.member, args.hops, args.ticks, args.shaped)
        return 0
    rate = measure(args.hops, args.ticks, args.in_process, args.shaped)
    print(
        json.dumps(
            {
                "hops": args.hops,
                "shaped": args.shaped,
                "in_process": args.in_process,
                "ticks_per_s": rate,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
