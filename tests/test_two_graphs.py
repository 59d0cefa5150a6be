"""Two graphs on one domain: a second simulator (or controller) started by mistake on the
same ROS_DOMAIN_ID.  The controller (the simulator) sees a second publisher of
/joint_states (/arm/joint_commands), refuses to mix them, says so in the log and on
/diagnostics, and takes the messages again once the second one is gone."""

from __future__ import annotations

import signal
import time

import pytest

from rosgraph import FIXTURES, Proc, scenario_node, stop_all

pytestmark = pytest.mark.ros

Q5 = FIXTURES / "q5_obstacle_avoidance.yaml"


def wait_for(pred, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.1)
    return pred()


def test_a_second_simulator_or_controller_is_refused_not_mixed(tmp_path):
    graph = Proc(
        "ros2", "run", "arm_bringup", "bringup", str(Q5), "--realtime", "--duration", "120",
        log=tmp_path / "bringup.log",
    )  # fmt: skip
    second = None
    try:
        assert wait_for(lambda: "starting:" in graph.text(), 60), graph.text()
        # a second simulator on the same domain: the controller refuses both graphs' states
        second = scenario_node(
            "arm_sim", "simulator", tmp_path, Q5, "mode:=realtime", "wait_for_subscribers:=0",
            log="second_simulator.log",
        )  # fmt: skip
        assert wait_for(lambda: "/joint_states has 2 publishers" in graph.text(), 30), graph.text()[
            -3000:
        ]
        text = graph.text()
        assert "a second graph on ROS_DOMAIN_ID" in text and "refused, not mixed" in text
        # with no answer the first simulator holds the arm with the safe torque
        assert wait_for(lambda: "applying the safe torque" in graph.text(), 30)
        stop_all(second)
        second = None
        assert wait_for(lambda: "/joint_states has one publisher again" in graph.text(), 30)
        assert wait_for(lambda: "controller is back" in graph.text(), 30), graph.text()[-3000:]
        # a second controller: the simulator refuses both controllers' commands
        mark = len(graph.text())
        second = scenario_node(
            "arm_control", "controller", tmp_path, Q5, "-r:__node:=controller2",
            log="second_controller.log",
        )  # fmt: skip
        assert wait_for(
            lambda: "/arm/joint_commands has 2 publishers" in graph.text()[mark:], 30
        ), graph.text()[-3000:]
        stop_all(second)
        second = None
        assert wait_for(
            lambda: "/arm/joint_commands has one publisher again" in graph.text()[mark:], 30
        )
        assert graph.p.poll() is None
    finally:
        if second is not None:
            stop_all(second)
        graph.p.send_signal(signal.SIGINT)
        stop_all(graph)
