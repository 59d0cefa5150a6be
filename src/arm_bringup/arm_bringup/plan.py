"""The plan of one bringup: the files, the nodes, where each runs, the real-time set-up.

Everything is checked before anything starts: the whole scenario against the parameter
tables of the nodes it runs (:func:`arm_sim.scenario.check_scenario`), the timed
parameter changes as the node would check them at that time, the executables in the
ament index.  A node that is not registered is an error, never skipped.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import yaml

from arm_msgs_py import names
from arm_msgs_py.paramspec import ParamError
from arm_msgs_py.realtime import ProcessPolicy, priority
from arm_msgs_py.sources import new_graph_id
from arm_sim.registry import node_package
from arm_sim.scenario import check_scenario, checked_changes, load_scenario

__all__ = ["Run", "find_executable"]

# a node's section in a parameter file: a top-level key that is a plain node name
_SECTION = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\s*:")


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
        composed = args.placement == "composed"
        self.local = {
            "in-process": list(self.nodes),
            "composed": ["controller", "simulator"],
            "separate": [],
        }[args.placement]
        # this process's real-time set-up (arm_msgs_py.realtime), before rclpy.init
        self.policy = ProcessPolicy.for_process(
            self.realtime and bool(self.local), base, composed=composed
        )
        self.commands = {
            n: find_executable(node_package(n), n) for n in self.nodes if n not in self.local
        }
        self.tmp = tempfile.TemporaryDirectory(prefix="arm_bringup_")
        controller = {"require_setpoint": True}
        if not self.realtime and "setpoint_wait" not in scen.params("controller"):
            # lockstep: sim time runs on the answers, so a state waits for its setpoint as
            # long as the trajectory is there, never for a time a loaded machine exceeds
            controller["setpoint_wait"] = "while_published"
        if self.realtime and "realtime_priority" not in scen.params("controller"):
            # separate processes: the controller's answering thread just below the
            # simulator's stepping thread (composed, it is the stepping thread)
            controller["realtime_priority"] = priority("controller", base)
        # timed changes: in lockstep the simulator holds at their times until they are made
        # (arm_bringup.watcher), in real time bringup hears the states to make them
        self.hold = not self.realtime and bool(self.changes)
        # the run's identity, in every state and command: a stray graph on the domain is
        # refused by its nodes, never mixed in (arm_msgs_py.sources)
        self.graph_id = new_graph_id()
        controller["graph_id"] = self.graph_id
        trajectory = {"ros__parameters": {"graph_id": self.graph_id}}
        overrides = {
            "simulator": {
                "ros__parameters": {
                    "graph_id": self.graph_id,
                    # all but itself and the bridge listen to /joint_states (composed, the
                    # controller hears them in the loop), and bringup when it makes timed
                    # parameter changes in real time
                    "wait_for_subscribers": len(self.nodes)
                    - 1
                    - len(bridge)
                    - composed
                    + (bool(self.changes) and not self.hold),
                    "stop_time": float(self.duration),
                    **({"mode": "realtime"} if args.realtime else {}),
                    **({"hold_at": sorted({c.t for c in self.changes})} if self.hold else {}),
                }
            },
            "controller": {"ros__parameters": controller},
            "trajectory": trajectory,
        }
        if bridge:
            overrides["foxglove_bridge"] = {
                "ros__parameters": {"port": int(args.foxglove), "graph_id": self.graph_id}
            }
        if args.record:
            recorded = list(built["recorder"].topics or names.TOPIC_TYPES)
            overrides["recorder"] = {
                "ros__parameters": {
                    "graph_id": self.graph_id,
                    "output": str(Path(args.record).resolve()),
                    "scenario_files": [str(f.resolve()) for f in files],
                    # the run starts once the recording has the loop's every topic from its
                    # first message (the simulator waits for the recorder on /joint_states)
                    "wait_for_publishers": sorted(
                        t
                        for n in self.nodes
                        for t in names.LOOP_TOPICS.get(n, ())
                        if t in recorded and names.JOINT_STATES in recorded
                    ),
                }
            }
        self.override_file = Path(self.tmp.name, "bringup_overrides.yaml")
        self.override_file.write_text(yaml.safe_dump(overrides))
        self.namespace = args.namespace
        # in a namespace the nodes' sections must name it (rcl matches a section to the
        # node's full name): the files are given as copies whose sections do
        given = [*files, self.override_file]
        if self.namespace != "/":
            given = [self._in_namespace(f, i) for i, f in enumerate(given)]
        self.ros_args = ["--ros-args", *self.namespace_args]
        for f in given:
            self.ros_args += ["--params-file", str(f.resolve())]
        if args.quiet:  # the nodes' logs but their errors (rclpy logs to stderr)
            self.ros_args += ["--log-level", "error"]

    @property
    def namespace_args(self) -> list[str]:
        """The remaps that put a node in the run's namespace, its clock with it."""
        ns = self.namespace
        if ns == "/":
            return []
        return ["-r", f"__ns:={ns}", "-r", f"{names.CLOCK}:={ns}{names.CLOCK}"]

    def _in_namespace(self, path: Path, index: int) -> Path:
        """A copy of the parameter file ``path`` whose node sections name the namespace
        (``simulator:`` -> ``/left/simulator:``; ``/**`` and ``/**/node`` stay).  Only the
        top-level keys are rewritten, as text: every value stays as written (a YAML round
        trip would turn ``"y"`` into ``y``, which rcl reads as a bool)."""
        lines = []
        for line in path.read_text().splitlines(keepends=True):
            m = _SECTION.match(line)
            lines.append(f"{self.namespace}/{line}" if m else line)
        copy = Path(self.tmp.name, f"{index:02d}_{path.name}")
        copy.write_text("".join(lines))
        return copy

    @property
    def mode(self) -> str:
        return {
            "in-process": "in-process",
            "composed": "composed: the controller in the simulator's loop",
            "separate": "separate processes",
        }[self.args.placement]
