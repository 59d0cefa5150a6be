"""The shipped Foxglove layout: valid, and every panel reads a topic the graph publishes."""

from __future__ import annotations

import json
import re
from pathlib import Path

from arm_msgs_py.names import TOPIC_TYPES

LAYOUT = Path(__file__).resolve().parents[1] / "config" / "foxglove" / "arm.json"


def panels(node):
    if isinstance(node, str):
        yield node
    else:
        yield from panels(node["first"])
        yield from panels(node["second"])


def test_layout_panels_and_topics():
    layout = json.loads(LAYOUT.read_text())
    ids = set(panels(layout["layout"]))
    assert ids == set(layout["configById"])
    assert any(i.startswith("3D!") for i in ids) and sum(i.startswith("Plot!") for i in ids) >= 3
    three_d = next(v for k, v in layout["configById"].items() if k.startswith("3D!"))
    assert three_d["followTf"] == "world" and three_d["topics"]["/arm/markers"]["visible"]
    # a click in the 3D panel publishes a point on the goal topic; parameters are a panel
    assert three_d["publish"]["type"] == "point"
    assert three_d["publish"]["pointTopic"] == "/arm/goal" in TOPIC_TYPES
    assert any(i.startswith("Parameters!") for i in ids)
    # the robot model: the URDF from /robot_description, posed by /joint_states
    urdf = [v for v in three_d["layers"].values() if v["layerId"] == "foxglove.Urdf"]
    assert len(urdf) == 1 and urdf[0]["sourceType"] == "topic"
    assert urdf[0]["topic"] == "/robot_description" in TOPIC_TYPES
    assert (
        urdf[0]["controlMode"] == "jointStates" and urdf[0]["jointStatesTopic"] == "/joint_states"
    )
    for pid, cfg in layout["configById"].items():
        for path in [p["value"] for p in cfg.get("paths", [])] + [cfg.get("topicPath", "")]:
            if path:
                topic = re.match(r"(/[A-Za-z0-9_/]+?)(\.|$)", path).group(1)
                assert topic in TOPIC_TYPES, (pid, path)


def test_each_scenario_has_a_layout_whose_plots_follow_its_coordinates():
    """config/foxglove/<scenario>.json is what tools/foxglove_layout.py makes (it cannot go
    stale), and its task-error plot names each row as the controller labels it."""
    import sys

    sys.path.insert(0, str(LAYOUT.parents[2] / "tools"))
    from foxglove_layout import shipped

    from arm_sim.scenario import check_scenario, load_scenario

    layouts = shipped()
    assert len(layouts) == 8
    for path, layout in layouts.items():
        assert json.loads(path.read_text()) == layout, (
            f"{path.name}: run tools/foxglove_layout.py --all"
        )
        scen = LAYOUT.parents[1] / "scenarios" / f"{path.stem}.yaml"
        built = check_scenario(load_scenario(scen))
        stack = built["controller"].controller.stack
        labels = [
            f"{t.name}/{c}" if not t.name == "obstacle" else None
            for t in stack.tasks
            for c in t.coordinates
        ]
        for p in layout["configById"]["Plot!errors"]["paths"]:
            index = int(re.search(r"position\[(\d+)\]", p["value"]).group(1))
            assert labels[index] == p["label"], (path.name, p)
        coords = built["trajectory"].trajectory.coordinates
        for p in (
            layout["configById"]["Plot!joints"]["paths"] + layout["configById"]["Plot!ee"]["paths"]
        ):
            m = re.search(r"positions\[(\d+)\]", p["value"])
            if m:
                assert p["label"] == f"{coords[int(m.group(1))]} setpoint", (path.name, p)
