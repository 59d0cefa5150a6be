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
    for pid, cfg in layout["configById"].items():
        for path in [p["value"] for p in cfg.get("paths", [])] + [cfg.get("topicPath", "")]:
            if path:
                topic = re.match(r"(/[A-Za-z0-9_/]+?)(\.|$)", path).group(1)
                assert topic in TOPIC_TYPES, (pid, path)
