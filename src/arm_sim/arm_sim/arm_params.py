"""The arm's description as parameters: the table every node that models the arm shares
(simulator, controller, trajectory), and what it builds (the robot model, the joint
limits).  The obstacles are world state (:data:`arm_sim.world.WORLD_PARAMS`).

Which model: the ``arm.*`` numbers, or a planar URDF (every joint turning about z, its
frames unrotated in the x-y plane), are the compiled :class:`~arm_sim.model.PlanarArm`;
any other serial URDF, or one given ``arm.joints`` or ``arm.end_effector``, is a
:class:`~arm_sim.spatial_arm.SpatialArm` (Pinocchio, loaded only then)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from arm_msgs_py.paramspec import ParamError, ParamSpec
from arm_sim.model import PlanarArm
from arm_sim.robot_files import RobotFileError, resolve
from arm_sim.robot_model import RobotModel
from arm_sim.urdf import DEFAULT_LINK_RADIUS, UrdfError, planar_arm_from_urdf, urdf_is_planar

__all__ = [
    "TORQUE_LIMITS",
    "torque_limits",
    "ARM_NAMES",
    "ARM_PARAMS",
    "LINK_NAMES",
    "arm_from_params",
    "arm_joints",
    "arm_values",
    "joint_limits",
    "per_joint_problems",
]

# The assignment's arm: three 1 m uniform rods of 1 kg (I = m l^2 / 12 about the centre).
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
        per_joint="each",
    ),
    ParamSpec(
        "arm.com_fractions",
        "double_array",
        [0.5, 0.5, 0.5],
        "centre of mass of link i at com_fraction_i * l_i along the link [-], in [0, 1]",
        low=0.0,
        high=1.0,
        read_only=True,
        per_joint="each",
    ),
    ParamSpec(
        "arm.link_inertias",
        "double_array",
        [1.0 / 12.0] * 3,
        "rotational inertia of link i about its centre of mass [kg m^2], >= 0",
        low=0.0,
        read_only=True,
        per_joint="each",
    ),
    ParamSpec(
        "arm.gravity",
        "double",
        9.81,
        "gravity [m/s^2]: along -y for a planar arm, along -z (the URDF convention) for a "
        "spatial one",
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
        per_joint="each_or_none",
    ),
    ParamSpec(
        "arm.joint_upper_limits",
        "double_array",
        [],
        "upper position limit of each joint [rad]; [] = none",
        read_only=True,
        per_joint="each_or_none",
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
        "the arm's URDF (a path, or package://pkg/path found through AMENT_PREFIX_PATH or an "
        "installed robot-description package): a planar one gives link_lengths, link_masses, "
        "com_fractions, link_inertias (and the joint limits, where it has them), which then "
        "need not be given; any other serial arm is modelled in 3D (Pinocchio), see "
        "arm.joints and arm.end_effector; '' = the arm.* numbers",
        read_only=True,
    ),
    ParamSpec(
        "arm.joints",
        "string_array",
        [],
        "a spatial arm's controlled joints, base to tip, by their URDF names ([] = those on "
        "the way to arm.end_effector, or every movable joint); the other movable joints (a "
        "hand's fingers) are locked",
        read_only=True,
    ),
    ParamSpec(
        "arm.end_effector",
        "string",
        "",
        "a spatial arm's controlled frame, a link or frame of its URDF ('' = the child link "
        "of the last controlled joint)",
        read_only=True,
    ),
)
ARM_NAMES = frozenset(s.name for s in ARM_PARAMS)
LINK_NAMES = ("arm.link_lengths", "arm.link_masses", "arm.com_fractions", "arm.link_inertias")


SPATIAL = "arm.spatial"  # arm_values: the SpatialArm of a spatial URDF (not a parameter)


def _spatial_arm(v: Mapping[str, Any]):
    """The SpatialArm of the values (ParamError with the reason)."""
    from arm_sim.spatial_arm import SpatialArm  # Pinocchio: loaded for a spatial arm only

    try:
        return SpatialArm(
            v["arm.urdf"],
            joints=list(v.get("arm.joints") or []) or None,
            end_effector=v.get("arm.end_effector") or None,
            gravity=float(v.get("arm.gravity", 9.81)),
        )
    except (OSError, ValueError) as exc:
        raise ParamError(f"arm.urdf: {v['arm.urdf']}: {exc}") from exc


def arm_values(p: Mapping[str, Any]) -> dict[str, Any]:
    """The ``arm.*`` values in effect: those given, or, with ``arm.urdf``, the URDF's links
    (and its joint limits where none are given); ParamError naming the file if it cannot
    be the arm.  For a spatial URDF, :data:`SPATIAL` holds its model."""
    v = {k: p[k] for k in ARM_NAMES if k in p}
    path = v.get("arm.urdf") or ""
    named = [k for k in ("arm.joints", "arm.end_effector") if v.get(k)]
    if not path:
        if named:
            raise ParamError(f"{', '.join(named)}: name joints and frames of arm.urdf, which is ''")
        return v
    try:
        planar = not named and urdf_is_planar(path)
    except UrdfError as exc:
        raise ParamError(f"arm.urdf: {path}: {exc}") from exc
    if not planar:
        arm = v[SPATIAL] = _spatial_arm(v)
        given = v.get("arm.joint_lower_limits") or v.get("arm.joint_upper_limits")
        if not given and np.all(np.isfinite(arm.lower)) and np.all(np.isfinite(arm.upper)):
            v["arm.joint_lower_limits"] = arm.lower.tolist()
            v["arm.joint_upper_limits"] = arm.upper.tolist()
        return v
    try:
        u = planar_arm_from_urdf(resolve(path))
    except (UrdfError, RobotFileError) as exc:
        raise ParamError(f"arm.urdf: {path}: {exc}") from exc
    v.update(zip(LINK_NAMES, (u.link_lengths, u.link_masses, u.com_fractions, u.link_inertias)))
    if u.lower and not v.get("arm.joint_lower_limits") and not v.get("arm.joint_upper_limits"):
        v["arm.joint_lower_limits"], v["arm.joint_upper_limits"] = u.lower, u.upper
    return v


def arm_joints(p: Mapping[str, Any]) -> int:
    """The number of joints of the arm the parameters declare."""
    v = arm_values(p)
    return v[SPATIAL].n if SPATIAL in v else len(v["arm.link_lengths"])


def arm_from_params(p: Mapping[str, Any]) -> RobotModel:
    """The robot model of the ``arm.*`` parameters (module doc: which one), a new one on
    each call (a model holds its scratch arrays); ParamError if they do not fit together."""
    v = arm_values(p)
    if SPATIAL in v:
        return v[SPATIAL]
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


# the actuators' limits: one spec for every node that applies or plans within them
TORQUE_LIMITS = ParamSpec(
    "torque_limits",
    "double_array",
    [],
    "actuator torque limit per joint [N m], > 0; [] = a spatial arm's URDF effort limits "
    "(where it states them all), else unlimited (the controller: the lowest-priority "
    "levels give way first when the stack asks for more)",
    low=1e-9,
    per_joint="each_or_none",
)


def torque_limits(p: Mapping[str, Any], n: int, arm: RobotModel | None = None) -> np.ndarray | None:
    """The ``torque_limits`` of checked values for an arm of ``n`` joints (None: unlimited);
    none given: the arm's own effort limits, where its URDF states them all (> 0, finite).
    ParamError if there is not one per joint (each value was checked by its spec)."""
    values = list(p["torque_limits"] or [])
    if not values:
        effort = None if arm is None else arm.effort_limits
        if effort is not None and len(effort) == n and np.all(np.isfinite(effort) & (effort > 0)):
            return np.asarray(effort, dtype=float).copy()
        return None
    if len(values) != n:
        raise ParamError(
            f"torque_limits: expected {n} values > 0 [N m] (one per joint), or [] for none; "
            f"got {values}"
        )
    return np.asarray(values, dtype=float)


# what sets the number of joints (a problem in one of them: the number is not known)
_JOINT_SOURCES = frozenset({"arm.link_lengths", "arm.urdf", "arm.joints", "arm.end_effector"})


def per_joint_problems(specs, v: Mapping[str, Any], given, bad) -> list[str]:
    """The arrays of one value per joint (``ParamSpec.per_joint``) with another number of
    values than the arm has joints, all in one line that says where the number comes
    from (a NodeParameters ``cross_check``; ``given``: the names set, ``bad``: those whose
    values failed, left out)."""
    if bad & _JOINT_SOURCES:
        return []
    try:
        n = arm_joints(v)
    except ParamError:
        return []  # the arm itself is the problem: build says which
    urdf = bool(v.get("arm.urdf"))
    wrong = []
    for spec in specs:
        if spec.per_joint is None or spec.name in bad or spec.name not in v:
            continue
        if urdf and spec.name in LINK_NAMES:
            continue  # the URDF's own
        k = len(v[spec.name])
        if k == n or (k == 0 and spec.per_joint == "each_or_none"):
            continue
        wrong.append(f"{spec.name} has {k}" + ("" if spec.name in given else " (its default)"))
    if not wrong:
        return []
    source = f"the chain of arm.urdf has {n}" if urdf else f"arm.link_lengths has {n} entries"
    return [
        f"the arm has {n} joints ({source}), and every per-joint array needs {n} values "
        f"(or [] where its description allows none): {'; '.join(wrong)}"
    ]
