"""Every package.xml declares what its package imports, so that rosdep on a full ROS
install gets it: a rosdep key per third-party import (ROS packages by their own name),
keys the ROS rosdep database lacks defined in the repository's rosdep.yaml, each a pinned
wheel of requirements.txt; and nothing declared that the package does not use."""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("arm_msgs_py", "arm_sim", "arm_control", "arm_bringup")
# an import and its rosdep key; None: not a dependency (the standard library of a later
# Python, imported where it exists, with the backport as the fallback)
KEYS = {
    "numpy": "python3-numpy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "numba": "python3-numba-pip",
    "mcap": "python3-mcap-pip",
    "rosbags": "python3-rosbags-pip",
    "backports": "python3-backports-zstd-pip",
    "compression": None,
    "mujoco": "python3-mujoco-pip",
    "foxglove": "python3-foxglove-sdk-pip",
    "pinocchio": "pinocchio",
    "distributed": "python3-distributed-pip",
    "pyarrow": "python3-pyarrow-pip",
    "optuna": "python3-optuna-pip",
}
# ROS packages imported by their package name
ROS = {
    "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "sensor_msgs",
    "geometry_msgs", "trajectory_msgs", "visualization_msgs", "diagnostic_msgs",
    "rosgraph_msgs",
}  # fmt: skip
# used without an import: the robots' package:// URIs (arm_sim.robot_files resolves them)
DATA = {"arm_sim": {"example-robot-data"}}
TEST = {"python3-pytest"}


def imports(package: str) -> set[str]:
    names = set()
    for path in (ROOT / "src" / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {"__future__", package}


def declared(package: str, tag: str) -> set[str]:
    root = ET.parse(ROOT / "src" / package / "package.xml").getroot()
    return {e.text.strip() for e in root.iter(tag)}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_import_is_declared_and_every_declaration_used(package):
    got = imports(package)
    unknown = got - set(KEYS) - ROS - set(PACKAGES)
    assert not unknown, f"{package} imports {sorted(unknown)}: give each its rosdep key here"
    need = {KEYS[n] for n in got if KEYS.get(n)} | (got & (ROS | set(PACKAGES)))
    need |= DATA.get(package, set())
    have = declared(package, "exec_depend") | declared(package, "depend")
    assert need - have == set(), f"{package}/package.xml lacks {sorted(need - have)}"
    assert have - need == set(), f"{package}/package.xml declares unused {sorted(have - need)}"
    assert declared(package, "test_depend") == TEST


def test_the_keys_rosdep_lacks_are_defined_as_pinned_wheels():
    rules = yaml.safe_load((ROOT / "rosdep.yaml").read_text())
    pins = {
        m.group(1).lower(): m.group(2)
        for m in re.finditer(r"^([A-Za-z0-9_.\-]+)(?:\[[^\]]*\])?==(\S+)", (ROOT / "requirements.txt").read_text(), re.M)
    }  # fmt: skip
    used = {k for k in KEYS.values() if k and k.endswith("-pip")}
    assert set(rules) == used
    for key in used:
        for os_name in ("debian", "ubuntu"):
            (wheel,) = rules[key][os_name]["pip"]["packages"]
            assert wheel.lower() in pins, (key, wheel)
