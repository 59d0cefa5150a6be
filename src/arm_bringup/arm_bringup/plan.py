"""The plan of one bringup: the files, the nodes, where each runs, the real-time set-up.

Everything is checked before anything starts: the whole scenario against the parameter
tables of the nodes it runs (:func:`arm_sim.scenario.check_scenario`), the timed
parameter changes as the node would check them at that time, the executables in the
ament index.  A node that is not registered is an error, never skipped.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import yaml

from arm_msgs_py.paramspec import ParamError, did_you_mean
from arm_msgs_py.realtime import ProcessPolicy, priority
from arm_sim.node_params import ParameterChange
from arm_sim.registry import node_package, node_parameters
from arm_sim.scenario import check_scenario, load_scenario

__all__ = ["Run", "checked_changes", "find_executable"]


def find_executable(package: str, executable: str) -> list[str]:
    """The command for ``ros2 run package executable``: the ament index lookup of
    ros2run (``<prefix>/lib/<package>/<executable>``)."""
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        marker = Path(prefix, "share", "ament_index", "resource_index", "packages", package)
        path = Path(prefix, "lib", package, executable)
        if marker.is_file() and path.is_file() and os.access(path, os.X_OK):
            return [str(path)]
    raise ParamError(
        f"ros2 run {package} {executable}: not found in the ament index (AMENT_PREFIX_PATH); "
        "is the workspace built and its environment active (source .venv/bin/activate)?"
    )


class Run:
    """The graph of one bringup (module doc); ``args`` as :func:`arm_bringup.cli.parse_args`
    makes them."""

    def __init__(self, args) -> None:
        self.args = args
        if args.record and Path(args.record).exists():  # before anything starts
            raise ValueError(
                f"--record: {args.record} already exists (a bag is never overwritten): "
                "choose another directory or remove it"
            )
        files = [Path(args.scenario), *map(Path, args.params)]
        scen = load_scenario(*files)
        bridge = ["foxglove_bridge"] if args.foxglove is not None else []
        self.nodes = (
            bridge
            + ["controller", "trajectory"]
            + (["recorder"] if args.record else [])
            + ["simulator"]
        )
        # the whole scenario, as the nodes will read it: never skipped
        built = check_scenario(scen, required=(*self.nodes, "bringup"))
        self.duration = args.duration if args.duration is not None else scen.duration()
        self.changes = checked_changes(scen, self.nodes, built["bringup"]["set_parameters"])
        self.dt = built["simulator"].physics.dt
        sim = built["simulator"].params
        # the effective mode, wherever it came from: the flag, the scenario, a params file
        self.realtime = bool(args.realtime) or sim["mode"] == "realtime"
        base = int(sim["realtime_priority"]) if self.realtime else 0
        self.trajectory_priority = priority("trajectory", base)
        if not self.duration > 0.0:
            raise ParamError(f"--duration: must be > 0 [s], got {self.duration}")
        # the nodes this process runs itself
        self.local = (
            list(self.nodes)
            if args.in_process
            else ["controller", "simulator"]
            if args.composed
            else []
        )
        # this process's real-time set-up (arm_msgs_py.realtime), before rclpy.init
        self.policy = ProcessPolicy.for_process(
            self.realtime and bool(self.local), base, composed=bool(args.composed)
        )
        self.commands = {
            n: find_executable(node_package(n), n) for n in self.nodes if n not in self.local
        }
        self.tmp = tempfile.TemporaryDirectory(prefix="arm_bringup_")
        controller = {"require_setpoint": True}
        if self.realtime and "realtime_priority" not in scen.params("controller"):
            # separate processes: the controller's answering thread just below the
            # simulator's stepping thread (composed, it is the stepping thread)
            controller["realtime_priority"] = priority("controller", base)
        overrides = {
            "simulator": {
                "ros__parameters": {
                    # all but itself and the bridge listen to /joint_states (composed, the
                    # controller hears them in the loop), and bringup when it has parameter
                    # changes to make at set times
                    "wait_for_subscribers": len(self.nodes)
                    - 1
                    - len(bridge)
                    - bool(args.composed)
                    + bool(self.changes),
                    "stop_time": float(self.duration),
                    **({"mode": "realtime"} if args.realtime else {}),
                }
            },
            "controller": {"ros__parameters": controller},
        }
        if bridge:
            overrides["foxglove_bridge"] = {"ros__parameters": {"port": int(args.foxglove)}}
        if args.record:
            overrides["recorder"] = {
                "ros__parameters": {
                    "output": str(Path(args.record).resolve()),
                    "scenario_files": [str(f.resolve()) for f in files],
                }
            }
        self.override_file = Path(self.tmp.name, "bringup_overrides.yaml")
        self.override_file.write_text(yaml.safe_dump(overrides))
        self.ros_args = ["--ros-args"]
        for f in [*files, self.override_file]:
            self.ros_args += ["--params-file", str(f.resolve())]

    @property
    def mode(self) -> str:
        if self.args.in_process:
            return "in-process"
        if self.args.composed:
            return "composed: the controller in the simulator's loop"
        return "separate processes"


def checked_changes(scen, nodes, changes) -> list[ParameterChange]:
    """``bringup.set_parameters`` checked as the node would check it at that time: a node
    of this run, a parameter it declares and may change, a value it accepts with the rest
    of its scenario (ParamError saying which and why)."""
    tables = node_parameters()
    out = []
    for c in changes:
        where = f"bringup.set_parameters: '{c.t:g} {c.node} {c.name}'"
        if c.node not in nodes:
            raise ParamError(f"{where}: {c.node!r} is not a node of this run ({nodes})")
        table = tables[c.node]
        spec = {s.name: s for s in table.specs}.get(c.name)
        if spec is None:
            raise ParamError(
                f"{where}: {c.node} has no parameter {c.name!r}{did_you_mean(c.name, table.names)}"
            )
        if spec.read_only:
            raise ParamError(
                f"{where}: {c.name} is read-only (it is fixed at start-up): set it in the "
                "scenario instead"
            )
        value = spec.check(c.value)
        values = {k: v for k, v in scen.params(c.node).items() if k in table.names}
        table.validate({**values, c.name: value}, strict=False)
        out.append(ParameterChange(c.t, c.node, c.name, value))
    return out
