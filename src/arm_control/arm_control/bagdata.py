"""Read a recorded run (rosbag2 directory or .mcap) back into :class:`RunData`.

Uses rosbags (AnyReader, Jazzy type store).  The configuration of the run comes
from the bag itself: every node publishes its parameters on
``/arm/configuration`` when it starts and after every change
(:mod:`arm_msgs_py.configuration`), so a bag recorded by hand knows its arm,
world, trajectory and controller as one from bringup does (whose recorder also
stores the scenario files in the metadata, ``custom_data: arm.scenario``).  The
controller's configurations split the run into :class:`Segment` s: what ran when.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from arm_control.rundata import RunData, Segment
from arm_msgs_py import names
from arm_msgs_py.configuration import Configuration, parse_configuration
from arm_msgs_py.parse import (
    MessageError,
    parse_joint_state,
    parse_pose,
    parse_setpoint,
    parse_task_errors,
    rotation_vector,
    time_to_ns,
)
from arm_sim.scenario import Scenario
from arm_sim.urdf import UrdfError, urdf_is_planar

__all__ = ["BagError", "read_bag", "read_scenario"]

NEEDED = (names.JOINT_STATES,)


class BagError(ValueError):
    """A path that is not a readable bag, or a bag without the needed topics."""


def read_scenario(path: Path) -> Scenario:
    """The scenario the recorder stored in the bag's metadata (empty if none)."""
    meta = path / "metadata.yaml" if path.is_dir() else path.with_name("metadata.yaml")
    if not meta.is_file():
        return Scenario()
    info = yaml.safe_load(meta.read_text()).get("rosbag2_bagfile_information", {})
    text = (info.get("custom_data") or {}).get("arm.scenario")
    return (
        Scenario.from_document(yaml.safe_load(text), f"{meta}: arm.scenario")
        if text
        else Scenario()
    )


def read_bag(path: str | Path) -> RunData:
    """The run in a bag: states, torques, setpoints, task errors, end-effector path.

    Every message is read with the validated parsers of :mod:`arm_msgs_py.parse`;
    an unusable message is a BagError naming it."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag directory or file")
    if path.is_dir() and not (path / "metadata.yaml").is_file() and not list(path.glob("*.mcap")):
        raise BagError(f"{path}: not a bag (no metadata.yaml or .mcap inside)")
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as exc:  # rosbags raises several types for unreadable bags
        raise BagError(f"{path}: cannot read as a bag ({exc})") from exc
    try:
        topics = {c.topic for c in reader.connections}
        missing = [t for t in NEEDED if t not in topics]
        if missing:
            raise BagError(f"{path}: the bag has no {missing} (topics: {sorted(topics)})")
        states: dict[int, tuple] = {}
        setpoints: dict[int, dict] = {}
        errors: dict[int, tuple] = {}
        poses: dict[int, tuple[float, float]] = {}
        configs: list[Configuration] = []
        contacts: dict[int, tuple[float, float]] = {}
        read = (
            names.JOINT_STATES, names.SETPOINT, names.TASK_ERRORS, names.EE_POSE,
            names.CONTACT_FORCE,
        )  # fmt: skip
        wanted = [c for c in reader.connections if c.topic in (*read, names.CONFIGURATION)]
        for conn, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            try:
                if conn.topic == names.JOINT_STATES:
                    joint_names = [str(n) for n in msg.name]
                    _, q, qd, effort = parse_joint_state(msg, joint_names)
                    states[time_to_ns(msg.header.stamp)] = (joint_names, q, qd, effort)
                elif conn.topic == names.SETPOINT:
                    t, ref = parse_setpoint(msg, tuple(str(c) for c in msg.joint_names))
                    setpoints[t] = {
                        c: (ref.position[i], ref.velocity[i], ref.acceleration[i])
                        for i, c in enumerate(ref.coordinates)
                    }
                elif conn.topic == names.TASK_ERRORS:
                    te = parse_task_errors(msg)
                    errors[te.stamp_ns] = (te.labels, te.error, te.activation)
                elif conn.topic == names.CONFIGURATION:
                    configs.append(parse_configuration(msg.data))
                elif conn.topic == names.CONTACT_FORCE:
                    f = msg.wrench.force
                    if not (math.isfinite(f.x) and math.isfinite(f.y)):
                        raise MessageError(f"{names.CONTACT_FORCE}: non-finite force")
                    contacts[time_to_ns(msg.header.stamp)] = (f.x, f.y)
                else:
                    t, position, orientation = parse_pose(msg)
                    poses[t] = (position, orientation)
            except MessageError as exc:
                raise BagError(f"{path}: {exc}") from exc
    finally:
        reader.close()
    if not states:
        raise BagError(f"{path}: {names.JOINT_STATES} has no messages")
    stamps = sorted(states)
    t = np.array(stamps) / 1e9
    q = np.array([states[s][1] for s in stamps])
    qd = np.array([states[s][2] for s in stamps])
    eff = np.array([np.zeros(q.shape[1]) if states[s][3] is None else states[s][3] for s in stamps])
    tau = np.vstack([eff[1:], eff[-1:]])  # effort at t_k+1 = torque applied over [t_k, t_k+1)
    coords = sorted({c for sp in setpoints.values() for c in sp})
    sp = {c: np.array([setpoints.get(s, {}).get(c, (np.nan,) * 3) for s in stamps]) for c in coords}
    task_errors, activation, coords_of = _task_rows(stamps, errors)
    scen = read_scenario(path)
    configured_by = "scenario files" if scen.sections or scen.common else ""
    configs.sort(key=lambda c: c.stamp_ns)
    if not configured_by and configs:  # a bag recorded by hand: the nodes said what ran
        scen = Scenario(sections={})
        for c in configs:
            scen.sections.setdefault(c.node, c.parameters)
        configured_by = names.CONFIGURATION
    params = {node: scen.params(node) for node in {*scen.sections, "simulator", "controller"}}
    ee = _end_effector(q, stamps, poses, params["simulator"])
    stack = tuple(params["controller"].get("task_stack", task_errors.keys()))
    segments = _segments(
        stamps, errors, [c for c in configs if c.node == "controller"], params["controller"]
    )
    contact_force = None
    if params["simulator"].get("engine") == "mujoco":
        # published on every tick in contact and once when it ends: zero elsewhere
        contact_force = np.array([contacts.get(s, (0.0, 0.0)) for s in stamps])
    return RunData(
        t, q, qd, tau, ee, sp, task_errors, activation, stack, params,
        coords_of, segments, configured_by, contact_force,
    )  # fmt: skip


def _end_effector(q: np.ndarray, stamps, poses: dict, sim: dict) -> np.ndarray:
    """(K, m) the end effector's coordinates at each state (NaN where its pose is not in
    the bag): a planar arm's theta (the sum of the joint angles), x, y; a spatial arm's
    x, y, z and its orientation as a rotation vector."""
    nan3, nan4 = np.full(3, np.nan), np.full(4, np.nan)
    at = [poses.get(s, (nan3, nan4)) for s in stamps]
    position = np.array([p for p, _ in at]).reshape(len(stamps), 3)
    orientation = np.array([o for _, o in at]).reshape(len(stamps), 4)
    if not _spatial(sim, position, orientation):
        return np.column_stack([q.sum(axis=1), position[:, :2]])
    rot = np.array([rotation_vector(o) if np.isfinite(o).all() else nan3 for o in orientation])
    return np.column_stack([position, rot.reshape(len(stamps), 3)])


def _spatial(sim: dict, position: np.ndarray, orientation: np.ndarray) -> bool:
    """Whether the simulator of a bag modelled a spatial arm: by its arm.* parameters, or,
    where its URDF is not on this machine, by the poses (a planar arm's lie in z = 0 and
    turn about z only)."""
    path = sim.get("arm.urdf") or ""
    if not path:
        return False
    if sim.get("arm.joints") or sim.get("arm.end_effector"):
        return True
    try:
        return not urdf_is_planar(path)
    except UrdfError:
        off_plane = np.abs(np.column_stack([position[:, 2:], orientation[:, :2]]))
        return bool(np.nanmax(off_plane, initial=0.0) > 0.0)


def _task_rows(stamps, errors) -> tuple[dict, dict, dict]:
    """Each task's rows of /arm/task_errors over the run (NaN where it did not run, or ran
    with other coordinates than the first time), and its coordinates."""
    coords_of: dict[str, tuple[str, ...]] = {}
    for labels, _, _ in errors.values():
        for task in dict.fromkeys(task for task, _ in labels):
            coords_of.setdefault(task, tuple(c for t, c in labels if t == task))
    task_errors, activation = {}, {}
    for task, coords in coords_of.items():
        rows_e = np.full((len(stamps), len(coords)), np.nan)
        rows_h = np.full((len(stamps), len(coords)), np.nan)
        for k, s in enumerate(stamps):
            e = errors.get(s)
            if e is None:
                continue
            idx = [i for i, (name, _) in enumerate(e[0]) if name == task]
            if tuple(e[0][i][1] for i in idx) == coords:
                rows_e[k] = e[1][idx]
                rows_h[k] = e[2][idx]
        task_errors[task], activation[task] = rows_e, rows_h
    return task_errors, activation, coords_of


def _segments(stamps, errors, configs: list[Configuration], base: dict) -> list[Segment]:
    """The controller's configurations as segments.  A change of the stack starts its
    segment at the first state answered with the new stack (the task errors say; the
    configuration's stamp is the controller's clock, up to a /clock period behind); a
    change of gains only, at the configuration's stamp.  Without configurations, each
    change of the stack in the task errors starts one."""
    t0, t_end = stamps[0], stamps[-1]
    stack_at = sorted(
        (s, tuple(dict.fromkeys(task for task, _ in e[0]))) for s, e in errors.items()
    )
    segs: list[Segment] = []
    if configs:
        for c in configs:
            stack = tuple(c.parameters.get("task_stack", ()))
            start = max(c.stamp_ns, t0)
            if segs and stack != segs[-1].task_stack:
                start = next(
                    (s for s, st in stack_at if s >= c.stamp_ns - 100_000_000 and st == stack),
                    start,
                )
            if start > t_end:
                break
            if segs and start <= segs[-1].start * 1e9 + 0.5:  # the same instant: the later wins
                segs.pop()
            segs.append(Segment(start / 1e9, stack, dict(c.parameters)))
    else:
        for s, stack in stack_at:
            if not segs or stack != segs[-1].task_stack:
                segs.append(Segment(s / 1e9, stack, {**base, "task_stack": list(stack)}))
    if segs:
        segs[0].start = t0 / 1e9
    return segs if len(segs) > 1 or configs else []
