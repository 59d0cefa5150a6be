"""The parameter tables of arm_sim's nodes (simulator, recorder, bringup) and the arm's.

Each table is a :class:`~arm_msgs_py.paramspec.NodeParameters`, registered under
the entry-point group ``arm.parameters`` (see setup.py) so a scenario is
validated against every node it configures.  ``ARM_PARAMS`` is shared with the
controller (its model of the arm); the obstacles are world state
(:data:`arm_sim.world.WORLD_PARAMS`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from arm_msgs_py import names
from arm_msgs_py.paramspec import NodeParameters, ParamError, ParamSpec
from arm_sim.model import PlanarArm
from arm_sim.physics import STICTION_VELOCITY, STRIBECK_VELOCITY, ArmPhysics, Friction
from arm_sim.urdf import DEFAULT_LINK_RADIUS, UrdfError, planar_arm_from_urdf
from arm_sim.world import WORLD_PARAMS, Obstacles

__all__ = [
    "ARM_PARAMS",
    "BRINGUP",
    "BRIDGE_CAPABILITIES",
    "FOXGLOVE_BRIDGE",
    "RECORDER",
    "SIMULATOR",
    "ParameterChange",
    "SimulatorSetup",
    "arm_from_params",
    "arm_joints",
    "arm_values",
    "joint_limits",
    "parse_parameter_change",
    "physics_from_params",
]

# The seed's arm: three 1 m uniform rods of 1 kg (I = m l^2 / 12 about the centre).
ARM_PARAMS = (
    ParamSpec(
        "arm.link_lengths",
        "double_array",
        [1.0, 1.0, 1.0],
        "link lengths l_i [m], > 0",
        low=1e-6,
        read_only=True,
    ),
    ParamSpec(
        "arm.link_masses",
        "double_array",
        [1.0, 1.0, 1.0],
        "link masses m_i [kg], > 0",
        low=1e-9,
        read_only=True,
    ),
    ParamSpec(
        "arm.com_fractions",
        "double_array",
        [0.5, 0.5, 0.5],
        "centre of mass of link i at com_fraction_i * l_i along the link [-], in [0, 1]",
        low=0.0,
        high=1.0,
        read_only=True,
    ),
    ParamSpec(
        "arm.link_inertias",
        "double_array",
        [1.0 / 12.0] * 3,
        "rotational inertia of link i about its centre of mass [kg m^2], >= 0",
        low=0.0,
        read_only=True,
    ),
    ParamSpec(
        "arm.gravity",
        "double",
        9.81,
        "gravity along -y [m/s^2]",
        low=0.0,
        high=100.0,
        read_only=True,
    ),
    ParamSpec(
        "arm.joint_lower_limits",
        "double_array",
        [],
        "lower position limit of each joint [rad]; [] = none",
        read_only=True,
    ),
    ParamSpec(
        "arm.joint_upper_limits",
        "double_array",
        [],
        "upper position limit of each joint [rad]; [] = none",
        read_only=True,
    ),
    ParamSpec(
        "arm.link_radius",
        "double",
        DEFAULT_LINK_RADIUS,
        "radius of each link's capsule [m]: what the MuJoCo engine collides with the "
        "obstacles, and the URDF's collision and visual geometry",
        low=1e-4,
        high=1.0,
        read_only=True,
    ),
    ParamSpec(
        "arm.urdf",
        "string",
        "",
        "a planar URDF file that is the arm: its links give link_lengths, link_masses, "
        "com_fractions, link_inertias (and the joint limits, where it has them), which then "
        "need not be given; '' = the arm.* numbers",
        read_only=True,
    ),
)
ARM_NAMES = frozenset(s.name for s in ARM_PARAMS)
LINK_NAMES = ("arm.link_lengths", "arm.link_masses", "arm.com_fractions", "arm.link_inertias")


def arm_values(p: Mapping[str, Any]) -> dict[str, Any]:
    """The ``arm.*`` values in effect: those given, or, with ``arm.urdf``, the URDF's links
    (and its joint limits where none are given); ParamError naming the file if it cannot
    be the arm."""
    v = {k: p[k] for k in ARM_NAMES if k in p}
    path = v.get("arm.urdf") or ""
    if not path:
        return v
    try:
        u = planar_arm_from_urdf(Path(path))
    except UrdfError as exc:
        raise ParamError(f"arm.urdf: {path}: {exc}") from exc
    v.update(zip(LINK_NAMES, (u.link_lengths, u.link_masses, u.com_fractions, u.link_inertias)))
    if u.lower and not v.get("arm.joint_lower_limits") and not v.get("arm.joint_upper_limits"):
        v["arm.joint_lower_limits"], v["arm.joint_upper_limits"] = u.lower, u.upper
    return v


def arm_joints(p: Mapping[str, Any]) -> int:
    """The number of joints of the arm the parameters declare."""
    return len(arm_values(p)["arm.link_lengths"])


def arm_from_params(p: Mapping[str, Any]) -> PlanarArm:
    """The PlanarArm of the ``arm.*`` parameters; ParamError if they do not fit together."""
    v = arm_values(p)
    try:
        return PlanarArm(
            v["arm.link_lengths"],
            v["arm.link_masses"],
            v["arm.com_fractions"],
            v["arm.link_inertias"],
            v["arm.gravity"],
        )
    except ValueError as exc:
        raise ParamError(f"arm.{exc}") from exc


def joint_limits(p: Mapping[str, Any], n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The validated joint limits ``(lower, upper)`` [rad] of the ``arm.*`` parameters for
    an ``n``-joint arm (None: unlimited); ParamError with the reason."""
    v = arm_values(p)
    lo, hi = v.get("arm.joint_lower_limits") or [], v.get("arm.joint_upper_limits") or []
    if not lo and not hi:
        return None
    lower, upper = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lower.shape != (n,) or upper.shape != (n,):
        raise ParamError(
            f"arm.joint_lower_limits, arm.joint_upper_limits: expected {n} values each (one per "
            f"joint), got {lower.size} and {upper.size}"
        )
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ParamError(
            "arm.joint_lower_limits, arm.joint_upper_limits: finite, and lower < upper for "
            f"every joint; got {lower.tolist()} and {upper.tolist()}"
        )
    return lower, upper


_PHYSICS_PARAMS = (
    *ARM_PARAMS,
    ParamSpec(
        "friction.viscous",
        "double_array",
        [0.0, 0.0, 0.0],
        "viscous friction F_v per joint [N m s/rad]",
        low=0.0,
        read_only=True,
    ),
    ParamSpec(
        "friction.coulomb",
        "double_array",
        [0.0, 0.0, 0.0],
        "Coulomb friction F_c per joint [N m]",
        low=0.0,
        read_only=True,
    ),
    ParamSpec(
        "friction.static",
        "double_array",
        [],
        "static (break-away) friction F_s >= F_c per joint [N m]; [] = coulomb",
        low=0.0,
        read_only=True,
    ),
    ParamSpec(
        "friction.stribeck_velocity",
        "double",
        STRIBECK_VELOCITY,
        "Stribeck velocity v_s [rad/s]",
        low=1e-6,
        read_only=True,
    ),
    ParamSpec(
        "friction.stiction_velocity",
        "double",
        STICTION_VELOCITY,
        "width of the smooth stiction region v_eps [rad/s]",
        low=1e-6,
        read_only=True,
    ),
    ParamSpec(
        "torque_limits",
        "double_array",
        [],
        "actuator torque limit per joint [N m]; [] = unlimited",
        low=1e-9,
        read_only=True,
    ),
    ParamSpec(
        "initial_positions", "double_array", [0.0, 0.0, 0.0], "q at t = 0 [rad]", read_only=True
    ),
    ParamSpec(
        "initial_velocities", "double_array", [], "qd at t = 0 [rad/s]; [] = zeros", read_only=True
    ),
    ParamSpec(
        "control_period",
        "double",
        0.001,
        "control period dt: one command is held per period [s]",
        low=1e-5,
        high=1.0,
        read_only=True,
    ),
    ParamSpec(
        "substeps",
        "integer",
        2,
        "RK4 steps inside one control period",
        low=1,
        high=1000,
        read_only=True,
    ),
    ParamSpec(
        "engine",
        "string",
        "native",
        "native: the compiled RK4 of the seed's dynamics and friction, joint limits as "
        "plastic stops, no contacts; mujoco: MuJoCo (RK4) from the same parameters, with "
        "contacts between the links and the obstacles and the joint limits as its ranges",
        choices=("native", "mujoco"),
        read_only=True,
    ),
    ParamSpec(
        "mode",
        "string",
        "lockstep",
        "lockstep: wait for the command of each state (deterministic, as fast as the graph allows); "
        "realtime: step on the wall clock with the latest command held",
        choices=("lockstep", "realtime"),
        read_only=True,
    ),
    ParamSpec(
        "realtime_priority",
        "integer",
        50,
        "SCHED_FIFO priority of the real-time stepping thread (50, as ros2_control's "
        "controller_manager uses); 0 = the normal scheduler.  Without the permission (root, "
        "CAP_SYS_NICE or an rtprio limit) it says so once and steps at normal priority",
        low=0,
        high=99,
        read_only=True,
    ),
    ParamSpec(
        "command_timeout",
        "double",
        1.0,
        "wall time without a command after which the simulator applies the safe torque [s]",
        low=1e-3,
        high=60.0,
    ),
    ParamSpec(
        "clock_every",
        "integer",
        10,
        "publish /clock every this many ticks (10: 100 Hz at 1 kHz, as gazebo_ros publishes it; "
        "every node with use_sim_time wakes for each /clock message)",
        low=1,
        high=100000,
    ),
    ParamSpec(
        "pose_every",
        "integer",
        1,
        "publish /arm/ee_pose every this many ticks (1: every state, so a recording has the "
        "end-effector pose of each one)",
        low=1,
        high=100000,
    ),
    ParamSpec(
        "marker_every",
        "integer",
        10,
        "publish /arm/markers every this many ticks; the drawn path gets a point as often",
        low=1,
        high=100000,
    ),
    ParamSpec(
        "path_length",
        "integer",
        200,
        "end-effector path points drawn in /arm/markers (one per marker_every ticks)",
        low=0,
        high=100000,
    ),
)


def physics_from_params(p: Mapping[str, Any]) -> tuple[ArmPhysics, np.ndarray, np.ndarray]:
    """``(physics, q0, qd0)`` from the simulator parameters."""
    arm = arm_from_params(p)
    n = arm.n
    try:
        friction = Friction.create(
            n,
            viscous=p["friction.viscous"],
            coulomb=p["friction.coulomb"],
            static=p["friction.static"] or None,
            stribeck_velocity=p["friction.stribeck_velocity"],
            stiction_velocity=p["friction.stiction_velocity"],
        )
        common = dict(
            torque_limits=p["torque_limits"] or None,
            dt=p["control_period"],
            substeps=int(p["substeps"]),
            joint_limits=joint_limits(p, n),
        )
        if p["engine"] == "mujoco":
            from arm_sim.mujoco_engine import MujocoPhysics  # loads mujoco only when chosen

            world = Obstacles.from_params(p)
            physics = MujocoPhysics(
                arm,
                friction,
                **common,
                obstacles=world.segments,
                infinite_lines=world.infinite_lines,
                link_radius=float(p["arm.link_radius"]),
                obstacle_radius=world.radius,
            )
        else:
            physics = ArmPhysics(arm, friction, **common)
    except ValueError as exc:
        raise ParamError(str(exc)) from exc
    q0 = np.asarray(p["initial_positions"], dtype=float)
    qd0 = np.asarray(p["initial_velocities"] or [0.0] * n, dtype=float)
    if q0.shape != (n,):
        raise ParamError(f"initial_positions: expected {n} values for {n} links, got {q0.size}")
    if qd0.shape != (n,):
        raise ParamError(f"initial_velocities: expected {n} values (or []), got {qd0.size}")
    outside = np.flatnonzero((q0 < physics.lower) | (q0 > physics.upper))
    if outside.size:
        raise ParamError(
            f"initial_positions: joint(s) {outside.tolist()} start beyond the joint limits "
            f"({q0[outside].tolist()} outside lower {physics.lower[outside].tolist()}, upper "
            f"{physics.upper[outside].tolist()}): move the start inside, or widen "
            "arm.joint_lower_limits / arm.joint_upper_limits"
        )
    return physics, q0, qd0


class SimulatorSetup(NamedTuple):
    physics: ArmPhysics
    q0: np.ndarray  # (N,) [rad]
    qd0: np.ndarray  # (N,) [rad/s]
    obstacles: Obstacles
    params: Mapping[str, Any]  # every simulator parameter, checked


def _build_simulator(p: Mapping[str, Any]) -> SimulatorSetup:
    physics, q0, qd0 = physics_from_params(p)
    joint_limits(p, physics.arm.n)  # checked here: the URDF states them
    return SimulatorSetup(physics, q0, qd0, Obstacles.from_params(p), dict(p))


# the simulator node: physics, drawing, start-up and faults, and the world it draws
SIMULATOR_PARAMS = (
    *_PHYSICS_PARAMS,
    ParamSpec(
        "wait_for_subscribers",
        "integer",
        1,
        "lockstep starts when this many subscribers listen to /joint_states",
        low=0,
        high=100,
    ),
    ParamSpec(
        "start_delay",
        "double",
        0.25,
        "wall time to wait once the subscribers are there, so every topic's discovery settles [s]",
        low=0.0,
        high=60.0,
    ),
    ParamSpec(
        "stop_time",
        "double",
        0.0,
        "sim time at which the simulator stops stepping and holds (0 = run until stopped) [s]",
        low=0.0,
    ),
    ParamSpec(
        "safe_damping",
        "double",
        2.0,
        "joint damping D of the safe torque g(q) - D qd [N m s/rad]",
        low=0.0,
        high=1e4,
    ),
    ParamSpec(
        "hold_at",
        "double_array",
        [],
        "lockstep: sim times [s] at which the simulator holds before it publishes the state "
        "of the first tick at or after each, until that time is taken out of this list (bringup "
        "makes its timed parameter changes there, so they land on that tick, every run alike)",
        low=0.0,
    ),
)
SIMULATOR = NodeParameters(
    "simulator", (*SIMULATOR_PARAMS, *WORLD_PARAMS), _build_simulator, arm_joints
)


def _check_recorder(p: Mapping[str, Any]) -> dict[str, Any]:
    unknown = [t for t in p["topics"] if t not in names.TOPIC_TYPES]
    if unknown:
        raise ParamError(f"topics: unknown {unknown}; known: {sorted(names.TOPIC_TYPES)}")
    return dict(p)


RECORDER = NodeParameters(
    "recorder",
    (
        ParamSpec(
            "output",
            "string",
            "",
            "bag directory to create (must not exist); '' = bags/run_<date>_<time>",
            read_only=True,
        ),
        ParamSpec(
            "topics",
            "string_array",
            [],
            f"topics to record; [] = all of {sorted(names.TOPIC_TYPES)}",
            read_only=True,
        ),
        ParamSpec(
            "scenario_files",
            "string_array",
            [],
            "scenario parameter files of the run, merged into the bag's metadata (custom_data "
            "arm.scenario); optional: the nodes' /arm/configuration in the bag says the same",
            read_only=True,
        ),
        ParamSpec(
            "compression",
            "string",
            "zstd",
            "MCAP chunk compression: zstd (Foxglove reads it natively) or none",
            choices=names.BAG_COMPRESSIONS,
            read_only=True,
        ),
        ParamSpec(
            "max_bag_size",
            "integer",
            0,
            "split the bag into files of about this many bytes, as rosbag2 does (0 = one file)",
            low=0,
            read_only=True,
        ),
        ParamSpec(
            "max_bag_duration",
            "double",
            0.0,
            "split the bag into files of this much sim time [s], as rosbag2 does (0 = one file)",
            low=0.0,
            read_only=True,
        ),
    ),
    _check_recorder,
)


# what a Foxglove client may do through the bridge (its capabilities parameter)
BRIDGE_CAPABILITIES = ("client_publish", "parameters", "time")


def _check_bridge(p: Mapping[str, Any]) -> dict[str, Any]:
    for key in ("topics", "client_topics"):
        bad = [t for t in p[key] if not t.startswith("/")]
        if bad:
            raise ParamError(f"{key}: expected absolute topic names (/...), got {bad}")
    unknown = [c for c in p["capabilities"] if c not in BRIDGE_CAPABILITIES]
    if unknown:
        raise ParamError(f"capabilities: unknown {unknown}; known: {list(BRIDGE_CAPABILITIES)}")
    bad = [w for w in p["writable_parameters"] if "." not in w]
    if bad:
        raise ParamError(f"writable_parameters: patterns of <node>.<param> (fnmatch), got {bad}")
    return dict(p)


FOXGLOVE_BRIDGE = NodeParameters(
    "foxglove_bridge",
    (
        ParamSpec(
            "port",
            "integer",
            8765,
            "TCP port of the Foxglove WebSocket server (0: any free port, logged)",
            low=0,
            high=65535,
            read_only=True,
        ),
        ParamSpec(
            "host",
            "string",
            "127.0.0.1",
            "address to listen on (0.0.0.0: every interface)",
            read_only=True,
        ),
        ParamSpec(
            "topics",
            "string_array",
            [],
            "topics to offer; [] = every topic of the graph, including those that appear later",
            read_only=True,
        ),
        ParamSpec(
            "max_rate",
            "double",
            100.0,
            "relay each topic's newest message this often [Hz] (0: every message; a viewer "
            "needs tens a second, and taking every message of a 1 kHz graph costs CPU the "
            "graph needs)",
            low=0.0,
            high=10000.0,
            read_only=True,
        ),
        ParamSpec(
            "discovery_period",
            "double",
            0.5,
            "how often new topics and nodes are looked for [s]",
            low=0.05,
            high=60.0,
            read_only=True,
        ),
        ParamSpec(
            "client_topics",
            "string_array",
            ["/arm/goal"],
            "the topics a client may publish into ROS (anything else it advertises is refused: "
            "a client must not command torques or fake states)",
            read_only=True,
        ),
        ParamSpec(
            "writable_parameters",
            "string_array",
            ["controller.*", "trajectory.*"],
            "patterns (fnmatch) of <node>.<param> a client may set; the others are shown read-only",
            read_only=True,
        ),
        ParamSpec(
            "capabilities",
            "string_array",
            list(BRIDGE_CAPABILITIES),
            "what a client may do: client_publish, parameters (get and set), time; [time] is "
            "a read-only viewer",
            read_only=True,
        ),
        ParamSpec(
            "max_client_message_bytes",
            "integer",
            65536,
            "a client message larger than this is dropped (a goal is under 100 bytes)",
            low=64,
            high=2**24,
            read_only=True,
        ),
        ParamSpec(
            "max_client_rate",
            "double",
            10.0,
            "client messages per second each client channel may publish into ROS, in bursts of "
            "a second's worth; more are dropped (a flooding client cannot starve the graph)",
            low=0.1,
            high=10000.0,
            read_only=True,
        ),
    ),
    _check_bridge,
)


class ParameterChange(NamedTuple):
    """One entry of ``bringup.set_parameters``: at sim time ``t`` [s], set ``node``'s
    parameter ``name`` to ``value`` (as ``ros2 param set node name value`` would)."""

    t: float
    node: str
    name: str
    value: Any


def parse_parameter_change(entry: str) -> ParameterChange:
    """``"T NODE NAME VALUE"`` (VALUE in YAML, as ros2 param set takes it); ParamError
    with the expected form."""
    import yaml

    form = (
        "expected 'T NODE NAME VALUE' (sim time [s], node, parameter, YAML value), e.g. "
        "'1.5 controller task_stack [operational, posture]'"
    )
    parts = str(entry).split(maxsplit=3)
    if len(parts) != 4:
        raise ParamError(f"set_parameters: {entry!r}: {form}")
    try:
        t = float(parts[0])
        value = yaml.safe_load(parts[3])
    except (ValueError, yaml.YAMLError) as exc:
        raise ParamError(f"set_parameters: {entry!r}: {form} ({exc})") from exc
    if not (math.isfinite(t) and t >= 0.0):
        raise ParamError(f"set_parameters: {entry!r}: the time must be finite and >= 0 [s]")
    return ParameterChange(t, parts[1], parts[2], value)


def _check_bringup(p: Mapping[str, Any]) -> dict[str, Any]:
    if not math.isfinite(p["duration"]):
        raise ParamError(f"duration: must be finite [s], got {p['duration']!r}")
    out = dict(p)
    out["set_parameters"] = sorted(
        (parse_parameter_change(e) for e in p["set_parameters"]), key=lambda c: c.t
    )
    return out


# bringup reads its own section of a scenario file (it is not a ROS node)
BRINGUP = NodeParameters(
    "bringup",
    (
        ParamSpec(
            "duration",
            "double",
            5.0,
            "sim time to run the scenario for [s]",
            low=1e-6,
        ),
        ParamSpec(
            "set_parameters",
            "string_array",
            [],
            "parameter changes at set sim times, each 'T NODE NAME VALUE' (a YAML value), "
            "sent as ros2 param set sends them when /clock reaches T: e.g. '1.5 controller "
            "task_stack [operational, posture]' (a drill); checked against the node's table",
        ),
    ),
    _check_bringup,
)
