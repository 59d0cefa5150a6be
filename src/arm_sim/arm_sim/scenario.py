"""Scenario files: standard ROS 2 parameter files with a section per node.

    simulator:
      ros__parameters:
        arm: {link_lengths: [1.0, 1.0, 1.0], ...}   # nested or dotted names
    controller:
      ros__parameters: ...
    /**:                                           # applies to every node
      ros__parameters: {use_sim_time: true}

:func:`load_scenario` returns ``{node name: {dotted parameter name: value}}``
as the nodes would see them (``/**`` merged under each node's own section).
Pure Python (PyYAML).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

__all__ = [
    "NODES",
    "ScenarioError",
    "flatten",
    "load_scenario",
    "merge_scenarios",
    "scenario_duration",
]

NODES = ("simulator", "trajectory", "controller", "recorder", "bringup")


class ScenarioError(ValueError):
    """A scenario file that cannot be read as a ROS 2 parameter file; says where."""


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings to dotted names: ``{"arm": {"gravity": 9.81}} -> {"arm.gravity": 9.81}``."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def load_scenario(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a scenario file into per-node flat parameter dicts (see module doc)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read scenario file ({exc.strerror})") from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{p}: not valid YAML: {exc}") from exc
    if not isinstance(doc, Mapping):
        raise ScenarioError(f"{p}: expected a mapping of node names to 'ros__parameters' sections")
    sections: dict[str, dict[str, Any]] = {}
    for node, body in doc.items():
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise ScenarioError(f"{p}: section {node!r} has no 'ros__parameters' mapping")
        params = body["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ScenarioError(f"{p}: {node}.ros__parameters must be a mapping")
        sections[str(node).lstrip("/")] = flatten(params)
    common = {}
    for key in ("**", "*"):
        common.update(sections.pop(key, {}))
    return {node: {**common, **sections.get(node, {})} for node in {*sections, *NODES}}


def merge_scenarios(
    base: dict[str, dict[str, Any]], extra: dict[str, dict[str, Any]]
) -> dict[str, dict[str, Any]]:
    """``extra`` overrides ``base`` parameter by parameter (as a later --params-file does)."""
    return {node: {**base.get(node, {}), **extra.get(node, {})} for node in {*base, *extra}}


def scenario_duration(scenario: Mapping[str, Mapping[str, Any]]) -> float:
    """The run length a scenario gives in ``bringup.ros__parameters.duration`` [s] (default 5)."""
    value = scenario.get("bringup", {}).get("duration", 5.0)
    try:
        d = float(value)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(
            f"bringup.duration: expected a number of seconds, got {value!r}"
        ) from exc
    if not (math.isfinite(d) and d > 0.0):
        raise ScenarioError(f"bringup.duration: must be finite and > 0 [s], got {value!r}")
    return d
