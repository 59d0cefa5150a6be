"""The packages build with colcon into the ament layout, and `ros2 run` starts every executable."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rosgraph import ROOT, SCENARIOS, VENV_BIN, Proc, ros_env, stop_all

pytestmark = pytest.mark.ros

EXECUTABLES = {
    "arm_sim": ["simulator", "recorder", "bringup", "foxglove_bridge"],
    "arm_control": ["trajectory", "controller", "analyze", "offline", "sweep"],
    "arm_bringup": ["bringup"],
}


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """A fresh colcon build of src/ into a temporary folder."""
    ws = tmp_path_factory.mktemp("ws")
    colcon = VENV_BIN / "colcon"
    res = subprocess.run(
        [
            str(colcon),
            "build",
            "--base-paths",
            str(ROOT / "src"),
            "--build-base",
            str(ws / "build"),
            "--install-base",
            str(ws / "install"),
            "--event-handlers",
            "console_cohesion-",
        ],
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "COLCON_LOG_PATH": str(ws / "log")},
    )
    assert res.returncode == 0, res.stdout + res.stderr
    return ws / "install"


def env_for(install: Path) -> dict[str, str]:
    prefixes = [str(install / p) for p in ("arm_msgs_py", "arm_sim", "arm_control", "arm_bringup")]
    site = [
        str(
            install
            / p
            / "lib"
            / f"python{sys.version_info[0]}.{sys.version_info[1]}"
            / "site-packages"
        )
        for p in ("arm_msgs_py", "arm_sim", "arm_control", "arm_bringup")
    ]
    return ros_env(
        AMENT_PREFIX_PATH=os.pathsep.join([*prefixes, str(VENV_BIN.parent)]),
        PYTHONPATH=os.pathsep.join(site),
    )


def test_colcon_installs_every_executable_where_ros2run_looks(workspace):
    for package, exes in EXECUTABLES.items():
        marker = (
            workspace / package / "share" / "ament_index" / "resource_index" / "packages" / package
        )
        assert marker.is_file(), f"{package} is not registered in the ament index"
        assert (workspace / package / "share" / package / "package.xml").is_file()
        for exe in exes:
            path = workspace / package / "lib" / package / exe
            assert path.is_file() and os.access(path, os.X_OK), path


def test_ros2_standin_says_what_it_is():
    res = subprocess.run(
        ["ros2", "--help"], env=ros_env(), capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0 and "stand-in" in res.stdout
    res = subprocess.run(
        ["ros2", "run", "arm_sim", "nosuch"],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode != 0 and "No executable found" in res.stderr
    res = subprocess.run(
        ["ros2", "run", "nopkg", "x"], env=ros_env(), capture_output=True, text=True, timeout=60
    )
    assert res.returncode != 0 and "not found" in res.stderr


@pytest.mark.parametrize(
    ("package", "exe", "args", "ready"),
    [
        (
            "arm_sim",
            "simulator",
            ["--params-file", str(SCENARIOS / "q4_task_hierarchy.yaml")],
            "waiting for",
        ),
        (
            "arm_control",
            "controller",
            ["--params-file", str(SCENARIOS / "q5_obstacle_avoidance.yaml")],
            "task stack",
        ),
        (
            "arm_control",
            "trajectory",
            ["--params-file", str(SCENARIOS / "q3_operational_space.yaml")],
            "trajectory of",
        ),
        ("arm_sim", "recorder", ["-p", "output:=RECORD_DIR"], "recording"),
        ("arm_sim", "foxglove_bridge", ["-p", "port:=0"], "Foxglove WebSocket server on"),
    ],
)
def test_ros2_run_starts_each_node_from_the_fresh_build(
    workspace, tmp_path, package, exe, args, ready
):
    args = [a.replace("RECORD_DIR", str(tmp_path / "bag")) for a in args]
    cmd = ("ros2", "run", package, exe, "--ros-args", *args)
    proc = Proc(*cmd, log=tmp_path / f"{exe}.log", env=env_for(workspace), cwd=tmp_path)
    try:
        assert proc.wait_for(ready, timeout=30), proc.text()
        assert str(workspace) in _exe_of(proc.p.pid), "ros2 run did not use the fresh build"
    finally:
        code = proc.stop()
    assert code == 0, proc.text()


def _exe_of(pid: int) -> str:
    cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    return " ".join(part.decode() for part in cmdline)


@pytest.mark.parametrize(
    ("package", "exe"),
    [
        ("arm_bringup", "bringup"),
        ("arm_sim", "bringup"),  # the alias, for one release
        ("arm_control", "analyze"),
        ("arm_control", "offline"),
        ("arm_control", "sweep"),
    ],
)
def test_command_line_tools_answer_help(workspace, package, exe):
    res = subprocess.run(
        ["ros2", "run", package, exe, "--help"],
        env=env_for(workspace),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "usage" in res.stdout.lower()
    # the alias says once what the command is now; the others say nothing of it
    renamed = "is now 'ros2 run arm_bringup bringup'"
    assert res.stderr.count(renamed) == (1 if package == "arm_sim" else 0), res.stderr


@pytest.mark.parametrize(
    ("param", "reason"),
    [
        ("task_stack:=[flying]", ["unknown task", "flying", "known tasks"]),
        ("tasks.joint.kp:=-5.0", ["tasks.joint.kp", "-5.0"]),
        ("control_period:=0.0", ["control_period"]),
    ],
)
def test_a_node_with_bad_parameters_exits_with_the_reason(tmp_path, param, reason):
    exe = (
        ("arm_sim", "simulator")
        if param.startswith("control_period")
        else ("arm_control", "controller")
    )
    res = subprocess.run(
        ["ros2", "run", *exe, "--ros-args", "-p", param],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2, res.stdout + res.stderr
    for part in reason:
        assert part in res.stderr, (part, res.stderr)
    assert "Traceback" not in res.stderr  # a reason, not a crash


def test_the_everyday_ros2_commands_on_a_running_graph(tmp_path):
    """ros2 node list, topic list [-t], topic echo --once, topic hz, topic pub --once,
    param describe and dump, and bag info, as ros2cli prints them, against a graph in
    real time and the bag it records."""
    import yaml

    from arm_msgs_py.names import TOPIC_TYPES

    bag = tmp_path / "bag"
    graph = Proc(
        "ros2", "run", "arm_bringup", "bringup", str(SCENARIOS / "q4_task_hierarchy.yaml"),
        "--separate", "--realtime", "--duration", "120", "--record", str(bag),
        log=tmp_path / "bringup.log",
    )  # fmt: skip

    def ros2(*args, timeout=60):
        return subprocess.run(
            ["ros2", *args], env=ros_env(), capture_output=True, text=True, timeout=timeout
        )

    try:
        assert graph.wait_for("started at t", 60), graph.text()[-2000:]
        nodes = ros2("node", "list").stdout.split()
        assert {"/controller", "/simulator", "/trajectory", "/recorder"} <= set(nodes), nodes
        listed = ros2("topic", "list", "-t").stdout.splitlines()
        for topic, msgtype in TOPIC_TYPES.items():
            assert f"{topic} [{msgtype}]" in listed, (topic, listed)
        assert set(TOPIC_TYPES) <= set(ros2("topic", "list").stdout.split())
        echo = ros2("topic", "echo", "/arm/ee_pose", "--once")
        assert echo.returncode == 0 and echo.stdout.rstrip().endswith("---"), echo
        msg = yaml.safe_load(echo.stdout.rstrip()[:-3])
        assert set(msg) == {"header", "pose"} and msg["header"]["frame_id"] == "world"
        assert set(msg["pose"]["position"]) == {"x", "y", "z"}
        field = ros2("topic", "echo", "/joint_states", "--once", "--field", "name")
        assert yaml.safe_load(field.stdout.rstrip()[:-3]) == ["joint1", "joint2", "joint3"]
        hz = ros2("topic", "hz", "/joint_states", "--timeout", "3.5")
        rates = [
            float(line.split()[-1]) for line in hz.stdout.splitlines() if "average rate" in line
        ]
        # the rate itself depends on the machine (make bench measures real time): here the
        # verb's output as ros2cli prints it, from messages it counted
        assert rates and rates[-1] > 0.0, hz.stdout
        windows = [line for line in hz.stdout.splitlines() if "window:" in line]
        assert windows and int(windows[-1].split("window:")[-1]) > 0, hz.stdout
        missing = ros2("topic", "echo", "/nothing_here", "--once", timeout=60)
        assert missing.returncode != 0 and "does not appear to be published" in missing.stdout
        # a parameter's type, description and range, as ros2 param describe prints them
        desc = ros2("param", "describe", "/controller", "tasks.posture.kp")
        assert desc.returncode == 0, desc.stderr
        lines = desc.stdout.splitlines()
        assert lines[:2] == ["Parameter name: tasks.posture.kp", "  Type: double"], lines
        assert "  Constraints:" in lines and any(ln.startswith("    Max value: ") for ln in lines)
        # a trajectory as joint_trajectory_controller users send one, by coordinate name
        pub = ros2(
            "topic", "pub", "--once", "/arm/joint_trajectory",
            "trajectory_msgs/msg/JointTrajectory",
            "{joint_names: [theta], points: [{positions: [1.0], time_from_start: {sec: 2}}]}",
        )  # fmt: skip
        assert pub.returncode == 0, pub.stdout + pub.stderr
        assert graph.wait_for("/arm/joint_trajectory: 1 point(s) of ['theta'] taken", 30)
        typo = ros2("param", "describe", "/controller", "tasks.posture.kdd")
        assert typo.returncode == 1 and "Parameter not declared: tasks.posture.kdd" in typo.stdout
        # every parameter with its value, nested as ros2 param dump prints them
        dump = ros2("param", "dump", "/controller")
        doc = yaml.safe_load(dump.stdout)["/controller"]["ros__parameters"]
        assert doc["tasks"]["posture"]["kp"] == 25.0 and doc["task_stack"] == [
            "orientation", "posture"
        ], doc  # fmt: skip
    finally:
        stop_all(graph)
    info = ros2("bag", "info", str(bag))
    assert info.returncode == 0, info.stderr
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        total = reader.message_count
    assert f"Messages:          {total}" in info.stdout
    for topic, count in counts.items():
        assert f"Topic: {topic} | Type: {TOPIC_TYPES[topic]} | Count: {count} |" in info.stdout
    assert "Storage id:        mcap" in info.stdout
    assert "ROS Distro:        jazzy" in info.stdout
    assert "Recorded at:       20" in info.stdout  # the wall-clock day; the log times are sim time


def test_a_node_warns_about_parameters_it_does_not_declare_and_about_defaults(tmp_path):
    """ROS drops a parameter override that a node does not declare, silently: the nodes
    say so, by full name with the closest real one; and a node given nothing says it runs
    on its defaults."""
    typo = tmp_path / "typo.yaml"
    typo.write_text(
        "controller:\n  ros__parameters:\n    task_stack: [joint]\n    tasks:\n"
        "      posture: {kdd: 3.0}\n/**:\n  ros__parameters:\n    initial_positions: [0.0, 0.0, 0.0]\n"
    )
    ctrl = Proc(
        "ros2", "run", "arm_control", "controller", "--ros-args", "--params-file", str(typo),
        log=tmp_path / "controller.log",
    )  # fmt: skip
    bare = Proc("ros2", "run", "arm_control", "trajectory", log=tmp_path / "trajectory.log")
    try:
        assert ctrl.wait_for("did you mean", 30), ctrl.text()
        assert bare.wait_for("running on the defaults", 30), bare.text()
    finally:
        stop_all(ctrl, bare)
    text = ctrl.text()
    assert (
        "'tasks.posture.kdd' is not a parameter of this node (ignored); did you mean 'tasks.posture.kd'?"
        in text
    )
    assert "initial_positions" not in text  # a /** parameter of another node (the simulator)
