"""Read a recorded run (rosbag2 directory or .mcap) back into :class:`RunData`.

Uses rosbags (AnyReader, Jazzy type store).  The scenario parameters come from
the bag's metadata (``custom_data: arm.scenario``, written by the recorder
when bringup records); without them, metrics that need the obstacles or gains
are left out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from arm_control.rundata import RunData
from arm_msgs_py import names
from arm_msgs_py.parse import (
    MessageError,
    parse_joint_state,
    parse_pose,
    parse_setpoint,
    parse_task_errors,
    time_to_ns,
)
from arm_sim.scenario import Scenario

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
        wanted = [
            c
            for c in reader.connections
            if c.topic in (names.JOINT_STATES, names.SETPOINT, names.TASK_ERRORS, names.EE_POSE)
        ]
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
                else:
                    t, _, x, y = parse_pose(msg)
                    poses[t] = (x, y)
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
    xy = np.array([poses.get(s, (np.nan, np.nan)) for s in stamps])
    ee = np.column_stack([q.sum(axis=1), xy])
    coords = sorted({c for sp in setpoints.values() for c in sp})
    sp = {c: np.array([setpoints.get(s, {}).get(c, (np.nan,) * 3) for s in stamps]) for c in coords}
    task_errors: dict[str, np.ndarray] = {}
    activation: dict[str, np.ndarray] = {}
    if errors:
        labels = next(iter(errors.values()))[0]
        tasks = list(dict.fromkeys(task for task, _ in labels))
        for task in tasks:
            idx = [i for i, (name, _) in enumerate(labels) if name == task]
            rows_e, rows_h = [], []
            for s in stamps:
                e = errors.get(s)
                if e is None or e[0] != labels:  # the stack changed or no message: no value
                    rows_e.append(np.full(len(idx), np.nan))
                    rows_h.append(np.full(len(idx), np.nan))
                else:
                    rows_e.append(e[1][idx])
                    rows_h.append(e[2][idx])
            task_errors[task] = np.array(rows_e)
            activation[task] = np.array(rows_h)
    scen = read_scenario(path)
    params = {node: scen.params(node) for node in {*scen.sections, "simulator", "controller"}}
    stack = tuple(params["controller"].get("task_stack", task_errors.keys()))
    return RunData(t, q, qd, tau, ee, sp, task_errors, activation, stack, params)
