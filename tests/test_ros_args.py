"""A params file that rcl would refuse is refused first, by every executable: the path,
the fault, exit status 2, no traceback (arm_msgs_py.ros_args)."""

from __future__ import annotations

import pytest

from arm_msgs_py.ros_args import params_file_problems, params_files

from rosgraph import FIXTURES, ros2


def test_the_params_files_are_those_after_ros_args():
    args = ["prog", "--params-file", "not-ros.yaml", "--ros-args", "--params-file", "a.yaml",
            "-p", "x:=1", "--params-file", "b.yaml", "--", "--params-file", "c.yaml"]  # fmt: skip
    assert params_files(args) == ["a.yaml", "b.yaml"]


def test_each_kind_of_bad_file_is_named_with_its_fault(tmp_path):
    good = FIXTURES / "q4_task_hierarchy.yaml"
    (tmp_path / "tabs.yaml").write_text("a: [1, 2\n")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    (tmp_path / "flat.yaml").write_text("controller:\n  kp: 3\n")
    (tmp_path / "ns.yaml").write_text("/left:\n  controller:\n    ros__parameters:\n      a: 1\n")
    missing = tmp_path / "nope.yaml"
    assert params_file_problems(["x", "--ros-args", "--params-file", str(good)]) == []
    assert (
        params_file_problems(["x", "--ros-args", "--params-file", str(tmp_path / "ns.yaml")]) == []
    )
    lines = params_file_problems(
        ["x", "--ros-args"]
        + [
            a
            for f in (missing, "tabs.yaml", "list.yaml", "flat.yaml")
            for a in ("--params-file", str(tmp_path / f))
        ]  # fmt: skip
        + ["--params-file"]
    )
    assert lines[0] == f"--params-file {missing}: no such file"
    assert "tabs.yaml: not valid YAML (line 2)" in lines[1]
    assert "list.yaml: expected sections" in lines[2]
    assert "flat.yaml: section(s) ['controller'] have no 'ros__parameters:'" in lines[3]
    assert lines[4] == "--params-file: a path must follow it"


@pytest.mark.ros
@pytest.mark.parametrize(
    ("package", "executable"),
    [
        ("arm_sim", "simulator"),
        ("arm_control", "controller"),
        ("arm_control", "trajectory"),
        ("arm_sim", "recorder"),
        ("arm_sim", "foxglove_bridge"),
    ],  # fmt: skip
)
def test_every_node_refuses_a_missing_params_file_with_its_path_and_status_2(
    tmp_path, package, executable
):
    missing = tmp_path / "typo.yaml"
    res = ros2("run", package, executable, "--ros-args", "--params-file", str(missing), timeout=60)
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert f"error: --params-file {missing}: no such file" in res.stderr
    assert "Traceback" not in res.stderr and "RCLError" not in res.stderr
