"""analyze: metrics and plots of a recorded run (the assignment's lost figures).

    ros2 run arm_control analyze bags/demo [--out DIR]

Reads the bag with rosbags, prints a metrics table, writes ``metrics.json``
and PNG plots into ``DIR`` (default: ``<bag>/analysis``). Angles are in degrees
in the table and the plots (a task of positions and angles gets a row of each);
``metrics.json`` keeps SI units, rad and m, with each task's parts in m and deg:

* every run: ``torques.png`` (applied joint torques) and ``task_errors.png``
  (the tracking errors of the tasks that report one);
* each task of the stack that follows the trajectory: ``<task>.png``, its
  coordinates desired and actual (Q2: ``joint.png``; Q3 and Q5:
  ``operational.png``; Q4: ``orientation.png``);
* a stack of more than one level (Q4, Q5): ``hierarchy.png``, one panel per
  level from the highest, its coordinates and their reference (Q4: the
  end-effector angle reaching 90 degrees above the joints settling); after a
  stack switch each panel draws, and names in its title, the task its level held
  in each stretch, and the switch line carries the new stack;
* with obstacles in the world (Q5): ``path.png``, the end-effector path in the
  plane with the obstacle and its safety band, titled with what happened (the
  first contact, the entry into the band, or the closest it came), and ``clearance.png``, the
  distance of the end effector and of each link to the obstacles, and how many
  barrier rows the hierarchy held, over time;
* with the MuJoCo engine (contacts): ``contact.png``, the force of the obstacles on
  the arm over time (its magnitude and components) beside the clearance of the links.

The tasks are rebuilt from the run's controller parameters through the task
registry, and each task's coordinates are evaluated by the task itself, so a
new task gets its plots without a change here.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from arm_control.bagdata import BagError, read_bag
from arm_control.metrics import compute_metrics, format_table
from arm_control.plots import plot_comparison, plot_run

__all__ = ["main", "plot_run"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="analyze", description="Metrics (JSON + table) and PNG plots of a recorded run."
    )
    parser.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    parser.add_argument(
        "--out",
        default=None,
        help="directory for metrics.json and the plots (default: <bag>/analysis)",
    )
    parser.add_argument(
        "--compare",
        metavar="BAG",
        default=None,
        help="a second run of the same scenario (with the disturbance observer switched, "
        "say): compare.png puts their tracking errors and joint angles side by side",
    )
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        data = read_bag(args.bag)
        other = read_bag(args.compare) if args.compare else None
    except BagError as exc:
        print(f"analyze: {exc}", file=sys.stderr)
        return 2
    bag = Path(args.bag)
    out = Path(args.out) if args.out else (bag if bag.is_dir() else bag.parent) / "analysis"
    if other is not None:
        path = plot_comparison(data, other, out)
        print(f"plots:   {path}")
        return 0
    if not data.configured_by:
        print(
            f"analyze: warning: {bag} has no configuration (no /arm/configuration messages, no "
            "scenario in its metadata): the task, setpoint and obstacle plots are left out; "
            "record /arm/configuration (the recorder's default) to keep them",
            file=sys.stderr,
        )
    metrics = compute_metrics(data)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    paths = plot_run(data, out)
    print(format_table(metrics))
    print(f"metrics: {out / 'metrics.json'}")
    print("plots:   " + "\n         ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
