"""The transport floor: a bare rclpy ring with the graph's hop count and message types.

    python bench/ring.py [--hops 2] [--ticks 3000] [--in-process]

Process 0 publishes a JointState "state" on /ring/0; each process i relays what
it receives on /ring/i to /ring/(i+1) % hops as the same message type; when the
message comes back to process 0, the next tick starts.  Prints ticks/s.  Same
QoS and executor (EventsExecutor, spun with a timeout) as the arm nodes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from arm_msgs_py.ros_qos import CONTROL_QOS
from arm_msgs_py.spin import StopFlag, make_executor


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


def run_member(index: int, hops: int, ticks: int) -> None:
    flag = StopFlag()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = RingNode(index, hops, ticks)
    ex = make_executor("events")
    ex.add_node(node)
    try:
        while rclpy.ok() and not flag.stop:
            ex.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def measure(hops: int, ticks: int, in_process: bool) -> float:
    """Ticks per second of the ring (the first 10% are warm-up)."""
    procs = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    nodes = [RingNode(0, hops, ticks)]
    if in_process:
        nodes += [RingNode(i, hops, ticks) for i in range(1, hops)]
    else:
        for i in range(1, hops):
            procs.append(
                subprocess.Popen(
                    [sys.executable, __file__, "--member", str(i), "--hops", str(hops)]
                )
            )
    ex = make_executor("events")
    for n in nodes:
        ex.add_node(n)
    head = nodes[0]
    try:
        deadline = time.monotonic() + 20
        while head.pub.get_subscription_count() < 1 and time.monotonic() < deadline:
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
    parser.add_argument("--member", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.member is not None:
        run_member(args.member, args.hops, args.ticks)
        return 0
    rate = measure(args.hops, args.ticks, args.in_process)
    print(json.dumps({"hops": args.hops, "in_process": args.in_process, "ticks_per_s": rate}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
