"""Scenario files: standard ROS 2 parameter files with a section per node, loaded and
validated as a whole in one place (bringup and the offline runner both use it).

    /**:                                           # applies to every node
      ros__parameters:
        use_sim_time: true
        obstacles: {segments: [...], safety_distance: 0.1}   # world state, declared once
    simulator:
      ros__parameters:
        arm: {link_lengths: [1.0, 1.0, 1.0], ...}   # nested or dotted names
    controller:
      ros__parameters: ...

A :class:`Scenario` keeps the ``/**`` section apart from the nodes' own, as
ROS does: ``params(node)`` is what that node reads (``/**`` under its own
section).  :func:`check_scenario` validates every section against the node
parameter tables registered in :mod:`arm_sim.registry`, strictly (a mistyped
name is an error), and returns the core objects each node would build.
Pure Python (PyYAML).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from arm_msgs_py.paramspec import ROS_PARAMETERS, ParamError, did_you_mean, flatten
from arm_sim.bringup_params import BRINGUP
from arm_sim.registry import node_parameters
from arm_sim.world import WORLD_NAMES

__all__ = [
    "COMMON",
    "add_scenario_arguments",
    "checked_changes",
    "scenario_arguments",
    "Scenario",
    "ScenarioError",
    "check_scenario",
    "flatten",
    "load_scenario",
]

COMMON = "/**"


class ScenarioError(ParamError):
    """A scenario file that cannot be read as a ROS 2 parameter file, or whose
    sections do not fit together; says where."""


@dataclass
class Scenario:
    """The parameters of a scenario: ``common`` (the ``/**`` section) and each node's own
    ``sections`` (flat dotted names)."""

    common: dict[str, Any] = field(default_factory=dict)
    sections: dict[str, dict[str, Any]] = field(default_factory=dict)

    @classmethod
    def from_document(cls, doc: Any, where: str = "scenario") -> Scenario:
        """From a parsed parameter file (``{node: {ros__parameters: {...}}}``)."""
        if not isinstance(doc, Mapping):
            raise ScenarioError(
                f"{where}: expected a mapping of node names to 'ros__parameters' sections"
            )
        scen = cls()
        for node, body in doc.items():
            if not isinstance(body, Mapping) or "ros__parameters" not in body:
                raise ScenarioError(f"{where}: section {node!r} has no 'ros__parameters' mapping")
            params = body["ros__parameters"]
            if not isinstance(params, Mapping):
                raise ScenarioError(f"{where}: {node}.ros__parameters must be a mapping")
            name = str(node)
            if name.startswith("/**/"):  # the node of that name in any namespace
                name = name[len("/**/") :]
            if name in ("/**", "**", "/*", "*"):
                scen.common.update(flatten(params))
            else:
                scen.sections.setdefault(name.lstrip("/"), {}).update(flatten(params))
        return scen

    def merged(self, extra: Scenario) -> Scenario:
        """``extra`` overrides this one parameter by parameter (as a later --params-file does)."""
        sections = {n: dict(v) for n, v in self.sections.items()}
        for node, values in extra.sections.items():
            sections.setdefault(node, {}).update(values)
        return Scenario({**self.common, **extra.common}, sections)

    def params(self, node: str) -> dict[str, Any]:
        """What ``node`` reads: the ``/**`` parameters under its own section's."""
        return {**self.common, **self.sections.get(node, {})}

    def document(self) -> dict[str, Any]:
        """As a ROS 2 parameter file (for the bag's metadata)."""
        doc: dict[str, Any] = {}
        if self.common:
            doc[COMMON] = {"ros__parameters": dict(self.common)}
        for node, values in self.sections.items():
            doc[node] = {"ros__parameters": dict(values)}
        return doc

    def duration(self) -> float:
        """The run length ``bringup.ros__parameters.duration`` [s] (default 5), validated."""
        return float(BRINGUP.validate(self.sections.get("bringup", {}))["duration"])


def load_scenario(*paths: str | Path) -> Scenario:
    """Read one or more scenario files (later ones override earlier ones)."""
    scen = Scenario()
    for path in paths:
        p = Path(path)
        try:
            text = p.read_text()
        except OSError as exc:
            raise ScenarioError(f"{p}: cannot read scenario file ({exc.strerror})") from exc
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{p}: not valid YAML: {exc}") from exc
        scen = scen.merged(Scenario.from_document(doc, str(p)))
    return scen


def check_scenario(scen: Scenario, required: tuple[str, ...] = ()) -> dict[str, Any]:
    """Validate a whole scenario and return ``{node: what the node builds}`` for every
    registered node (ScenarioError or ParamError name the field and say why).

    * every section names a registered node, and every name in it is that node's;
    * world state (``obstacles.*``) is declared under ``/**`` only, and every other
      ``/**`` name is a parameter of some node;
    * every node's values pass its table and build (a node without a section is
      checked with its defaults);
    * the nodes that know the arm agree on its number of joints.
    """
    tables = node_parameters(required)
    problems: list[str] = []
    unknown_sections = sorted(n for n in scen.sections if n not in tables)
    for n in unknown_sections:
        problems.append(
            f"unknown section {n!r}{did_you_mean(n, tables)}; the nodes are {sorted(tables)} "
            f"and {COMMON}"
        )
    for node, values in scen.sections.items():
        world = sorted(k for k in values if k in WORLD_NAMES)
        if world:
            problems.append(
                f"{node}: {world} are world state, read by the simulator and the controller: "
                f"declare them once for every node, under '{COMMON}: ros__parameters: "
                "obstacles: ...', not in a node's section"
            )
    known = set(ROS_PARAMETERS).union(*(t.names for t in tables.values()))
    for k in sorted(k for k in scen.common if k not in known):
        problems.append(f"{COMMON}: parameter {k!r} belongs to no node{did_you_mean(k, known)}")
    built: dict[str, Any] = {}
    joints: dict[str, int] = {}
    for node, table in tables.items():
        if node in unknown_sections:
            continue
        values = {
            **{k: v for k, v in scen.common.items() if k in table.names},
            **scen.sections.get(node, {}),
        }
        try:
            checked = table.check(values)
            built[node] = table.build_checked(checked)
        except ParamError as exc:  # every node's problems, not only the first one's
            problems += str(exc).splitlines()
            continue
        if table.joints is not None:
            joints[node] = table.joints(checked)
    if len(set(joints.values())) > 1:
        problems.append(
            "the nodes disagree on the arm's number of joints: "
            + ", ".join(f"{n} {j}" for n, j in sorted(joints.items()))
            + " (a node's joints are its arm.link_lengths; the trajectory's num_joints, if set, "
            "must agree: declare the arm once, under /**)"
        )
    problems += _kinematics_disagree(built)
    if problems:
        raise ScenarioError("\n".join(problems))
    return built


def _kinematics_disagree(built: dict) -> list[str]:
    """The trajectory measures its start with its own arm's kinematics: they must put the
    frame where the simulator's do (a controller may model the arm differently, on
    purpose; the trajectory's start is a measurement)."""
    sim, traj = built.get("simulator"), built.get("trajectory")
    arm = getattr(traj, "arm", None)
    if sim is None or arm is None or arm.n != sim.physics.arm.n:
        return []
    q0 = sim.q0
    mine, plant = arm.forward_kinematics(q0), sim.physics.arm.forward_kinematics(q0)
    if np.allclose(mine, plant, atol=1e-9):
        return []
    return [
        f"trajectory: its arm puts the end effector at {np.round(mine, 6).tolist()} for the "
        f"simulator's initial_positions, the simulator's at {np.round(plant, 6).tolist()}: "
        "the trajectory measures its start with the arm's kinematics, so declare the arm once "
        "for every node, under '/**: ros__parameters: arm: ...'"
    ]


def checked_changes(scen, nodes, changes) -> list:
    """``bringup.set_parameters`` checked as the node would check it at that time: a node
    of this run, a parameter it declares and may change, a value it accepts with the rest
    of its scenario (ParamError saying which and why)."""
    from arm_sim.bringup_params import ParameterChange

    tables = node_parameters()
    out = []
    for c in changes:
        where = f"bringup.set_parameters: '{c.t:g} {c.node} {c.name}'"
        if not c.t > 0.0:
            raise ParamError(
                f"{where}: the time must be > 0 s (set a value from the start in the scenario)"
            )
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


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """A scenario file and its overlays on a command line, as bringup and the offline loop
    take them: ``SCENARIO [--duration S] [--params EXTRA.yaml ...]``, the scenario before
    or after the options (see :func:`scenario_arguments`)."""
    parser.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario parameter file (config/scenarios/*.yaml); before or after the options",
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="sim time to run [s] (default: the scenario's)"
    )
    parser.add_argument(
        "--params",
        nargs="+",
        default=[],
        metavar="EXTRA.yaml",
        help="parameter files that override the scenario, in order",
    )


def scenario_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Complete what :func:`add_scenario_arguments` parsed: ``--params X.yaml S.yaml`` with
    no scenario before it ends with the scenario (a usage error if there is none)."""
    if args.scenario is None:
        if len(args.params) < 2:
            parser.error("the following arguments are required: scenario")
        args.scenario = args.params.pop()
