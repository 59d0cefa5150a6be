"""bringup: run a scenario as a ROS 2 graph, to a duration in sim time, then stop cleanly.

    ros2 run arm_bringup bringup config/scenarios/q5_obstacle_avoidance.yaml \\
        [--duration S] [--params EXTRA.yaml ...] [--record DIR]
        [--composed | --separate | --in-process] [--realtime] [--foxglove [PORT]]
        [--namespace NS]

Runs the simulator and the controller in this process with the controller's loop
inside the simulator's, as ros2_control's controller manager runs ``update()``
(:mod:`arm_control.composed`, ``--composed``, the default): the command path never
leaves the loop; the trajectory, (the recorder, the bridge) are processes of their
own, with the scenario file (and the extra files, later ones override).
``--separate`` starts every node as a process of its own, as ``ros2 run`` of each
does (the distributed way); ``--in-process`` all in this process on one executor (as
ROS 2 composition does: same topics, same results).  Composed is the default because
it is the better loop: twice the lockstep ticks/s, and in real time every state
answered in its own period (docs/realtime.md).  It follows
the simulator's /diagnostics, and when sim time reaches the duration (default:
the scenario's ``bringup.duration``) it stops every node it started: SIGINT,
then SIGTERM, then SIGKILL, each after a grace period.  It exits non-zero if a
node failed, and prints a summary.

Before anything starts, the whole scenario is validated against the parameter
tables of the nodes it runs (:mod:`arm_bringup.plan`); the nodes are found through
the declared registry (:mod:`arm_sim.registry`, entry points), and a node that is
not registered is an error, never skipped.  Modules: :mod:`~arm_bringup.cli` (this),
:mod:`~arm_bringup.plan`, :mod:`~arm_bringup.supervise`, :mod:`~arm_bringup.compose`,
:mod:`~arm_bringup.watcher`, :mod:`~arm_bringup.summary`.
"""

from __future__ import annotations

import argparse
import os
import sys

from arm_msgs_py import names
from arm_sim.scenario import add_scenario_arguments, scenario_arguments

__all__ = ["PLACEMENTS", "main", "parse_args", "with_placement"]

# where the nodes run: the flag, its value of ``args.placement``, its help
PLACEMENTS = {
    "--composed": (
        "composed",
        "(the default) the simulator and the controller in this process, the controller's "
        "loop in the simulator's (read -> update -> write in one tick, as ros2_control); "
        "the other nodes as processes",
    ),
    "--separate": (
        "separate",
        "every node a process of its own, as ros2 run starts them one by one",
    ),
    "--in-process": ("in-process", "all nodes in this process on one executor"),
}


def with_placement(args, default: str = "--separate") -> list[str]:
    """bringup's arguments ``args`` with the placement ``default`` added unless they name
    one (for scripts that measure one placement whatever bringup's default)."""
    if default not in PLACEMENTS:
        raise ValueError(f"placement {default!r}: one of {sorted(PLACEMENTS)}")
    args = [str(a) for a in args]
    return args if set(PLACEMENTS) & set(args) else [default, *args]


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="bringup", description=__doc__.split("\n\n")[0])
    add_scenario_arguments(parser)
    parser.add_argument(
        "--record",
        metavar="DIR",
        default=None,
        help="record the run to DIR (rosbag2: metadata.yaml + .mcap)",
    )
    placement = parser.add_mutually_exclusive_group()
    for flag, (value, help_text) in PLACEMENTS.items():
        placement.add_argument(
            flag, dest="placement", action="store_const", const=value, help=help_text
        )
    parser.set_defaults(placement="composed")
    parser.add_argument(
        "--realtime",
        action="store_true",
        help="the simulator steps on the wall clock at its control period (mode realtime) "
        "instead of lockstep",
    )
    parser.add_argument(
        "--foxglove",
        nargs="?",
        type=int,
        const=8765,
        default=None,
        metavar="PORT",
        help="start the Foxglove bridge with the graph (ws://localhost:PORT, default 8765)",
    )
    parser.add_argument(
        "--namespace",
        metavar="NS",
        default="/",
        help="run the whole graph in namespace NS (/left): every topic, service and "
        "parameter of its nodes under NS, as -r __ns:=NS makes it (the clock too: "
        "/clock is remapped to NS/clock); two graphs in two namespaces share a domain",
    )
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="wall-time limit of the whole run [s]"
    )
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="show none of the nodes' logs but their errors (the summary stays)",
    )
    args = parser.parse_args(argv)
    try:
        names.check_namespace(args.namespace)
    except ValueError as exc:
        parser.error(f"--namespace: {exc}")
    scenario_arguments(parser, args)
    return args


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from arm_bringup.plan import Run
    from arm_bringup.supervise import run_graph
    from arm_msgs_py.spin import apply_dds_defaults

    apply_dds_defaults()  # for this process and the nodes it starts
    try:
        run = Run(args)
    except (ValueError, OSError) as exc:
        print(f"bringup: {exc}", file=sys.stderr)
        return 2
    try:
        return run_graph(run)
    finally:
        run.tmp.cleanup()


if __name__ == "__main__":
    raise SystemExit(main())
