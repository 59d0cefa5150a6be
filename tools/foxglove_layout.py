#!/usr/bin/env python3
"""A Foxglove layout for one scenario: plots that follow its arm, trajectory and stack.

    python tools/foxglove_layout.py config/scenarios/q5_obstacle_avoidance.yaml > q5.json
    python tools/foxglove_layout.py --all     # config/foxglove/<scenario>.json for each shipped one

It starts from the general layout (``config/foxglove/arm.json``) and rewrites
three plots (and keeps the contact force's only where the world has obstacles): the joint angles with the setpoints of the joints (and theta) the
trajectory drives, each under its own name; the end-effector x, y with their
setpoints where the trajectory drives them; the task errors of the tracking
tasks, each row under ``<task>/<coordinate>`` at its index in
``/arm/task_errors`` (the stack's row order, as the controller publishes it).
``tests/test_foxglove_layout.py`` checks that the shipped files are what this
makes (they cannot go stale).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("arm_msgs_py", "arm_sim", "arm_control"):
    sys.path.insert(0, str(ROOT / "src" / _pkg))

from arm_control.metrics import tracking_tasks  # noqa: E402
from arm_msgs_py.names import task_error_label  # noqa: E402
from arm_sim.scenario import check_scenario, load_scenario  # noqa: E402

BASE = ROOT / "config" / "foxglove" / "arm.json"
SCENARIOS = ROOT / "config" / "scenarios"


def _path(value: str, label: str) -> dict:
    return {"value": value, "enabled": True, "timestampMethod": "headerStamp", "label": label}


def layout_for(scenario: Path) -> dict:
    """The layout of one scenario file (validated as bringup does)."""
    built = check_scenario(
        load_scenario(scenario), required=("simulator", "controller", "trajectory")
    )
    arm = built["simulator"].physics.arm
    spatial = "z" in arm.coordinates
    axes = ("x", "y", "z") if spatial else ("x", "y")
    coords = list(built["trajectory"].trajectory.coordinates)
    stack = built["controller"].controller.stack
    layout = json.loads(BASE.read_text())
    panels = layout["configById"]
    joints = panels["Plot!joints"]
    joints["title"] = "joint angles [rad] and their setpoints"
    joints["paths"] = [
        _path(f"/joint_states.position[{j}]", name) for j, name in enumerate(arm.joint_names)
    ]
    for i, c in enumerate(coords):
        if c in arm.joint_names or c == "theta":
            joints["paths"].append(
                _path(f"/arm/setpoint.points[0].positions[{i}]", f"{c} setpoint")
            )
    ee = panels["Plot!ee"]
    ee["title"] = f"end effector {', '.join(axes)} [m]" + (
        " and their setpoints" if set(axes) & set(coords) else ""
    )
    ee["paths"] = [_path(f"/arm/ee_pose.pose.position.{c}", c) for c in axes] + [
        _path(f"/arm/setpoint.points[0].positions[{i}]", f"{c} setpoint")
        for i, c in enumerate(coords)
        if c in axes
    ]
    if not built["simulator"].obstacles.segments.size:
        # no obstacle, no contact: the end-effector plot takes the contact plot's place
        del panels["Plot!contact"]
        column = layout["layout"]["second"]["second"]
        column["second"] = "Plot!ee"
    errors = panels["Plot!errors"]
    errors["title"] = "task errors X_des - X [rad, m]"
    errors["paths"] = []
    tracking = set(tracking_tasks(stack.names))
    for task, rows in zip(stack.tasks, stack.row_slices()):
        if task.name not in tracking:
            continue  # a barrier's rows are distances, not tracking errors
        for r, c in zip(range(rows.start, rows.stop), task.coordinates):
            errors["paths"].append(
                _path(f"/arm/task_errors.position[{r}]", task_error_label(task.name, c))
            )
    return layout


def shipped() -> dict[Path, dict]:
    """``{config/foxglove/<scenario>.json: its layout}`` for every shipped scenario."""
    return {
        BASE.with_name(f"{p.stem}.json"): layout_for(p) for p in sorted(SCENARIOS.glob("*.yaml"))
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", help="a scenario file; prints its layout")
    parser.add_argument("--all", action="store_true", help="write the shipped scenarios' layouts")
    args = parser.parse_args(argv)
    if args.all:
        for path, layout in shipped().items():
            path.write_text(json.dumps(layout, indent=2) + "\n")
            print(f"wrote {path.relative_to(ROOT)}")
        return 0
    if not args.scenario:
        parser.error("give a scenario file, or --all")
    print(json.dumps(copy.deepcopy(layout_for(Path(args.scenario))), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
