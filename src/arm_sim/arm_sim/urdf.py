"""The arm as URDF, both ways (pure: the standard library's XML, no ROS).

:func:`arm_urdf` writes the URDF of a :class:`~arm_sim.model.PlanarArm`, as
``robot_state_publisher`` would publish it on ``/robot_description``: a fixed
``world`` link, then per link ``i`` a revolute joint ``joint<i>`` about +z (the
names of ``/joint_states``) at the tip of the link before, and the link with

* its inertial: mass ``m_i``, centre of mass at ``r_i = com_fraction_i l_i`` along
  x, and the inertia tensor of a solid cylinder of the link's radius ``a`` whose
  inertia about z (and y) is the model's ``I_i``: ``diag(m a^2 / 2, I_i, I_i)``
  (only ``I_zz`` acts in the plane);
* its visual and collision geometry: a cylinder of radius ``a`` along the link;
* its limits: effort from the actuators' ``torque_limits``, position from the
  joint limits (``continuous`` without); URDF requires a velocity limit, and the
  arm has none: a large value stands for it.

then a fixed ``end_effector`` frame at the tip of the last link.  Gravity is not
part of URDF: the arm's is along -y of ``world`` (the plane is x-y).

:func:`planar_arm_from_urdf` reads a URDF back into the ``arm.*`` numbers, and
accepts exactly the arms the model is: a serial chain of revolute (or
continuous) joints from the root, each about +z, with no rotation in its
origin, each origin on the previous link's x axis (so the links lie along x), a
centre of mass on the link's x axis, and a fixed frame at the tip for the last
link's length.  Anything else is refused with the reason (a prismatic joint, a
tilted axis, a branch, an off-axis centre of mass, a missing inertial).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from arm_sim.model import PlanarArm

__all__ = [
    "DEFAULT_LINK_RADIUS",
    "PlanarUrdf",
    "UrdfError",
    "arm_urdf",
    "planar_arm_from_urdf",
    "urdf_is_planar",
]

DEFAULT_LINK_RADIUS = 0.04  # [m]
VELOCITY_LIMIT = 1000.0  # [rad/s] URDF requires one; the arm has no velocity limit
TOL = 1e-9


class UrdfError(ValueError):
    """A URDF that is not a planar arm the model can be (the message says why)."""


class PlanarUrdf(NamedTuple):
    """The arm's numbers as a URDF gives them (``arm.*`` parameters)."""

    link_lengths: list[float]
    link_masses: list[float]
    com_fractions: list[float]
    link_inertias: list[float]
    joint_names: list[str]
    lower: list[float]  # [] where the joints are unlimited
    upper: list[float]
    effort: list[float]  # [] where no joint states one


def _f(x: float) -> str:
    return repr(float(x))


def arm_urdf(
    arm: PlanarArm,
    joint_names: Sequence[str],
    torque_limits: Sequence[float] | None = None,
    lower: Sequence[float] | None = None,
    upper: Sequence[float] | None = None,
    radius: float = DEFAULT_LINK_RADIUS,
    name: str = "planar_arm",
) -> str:
    """The URDF text of ``arm`` (see the module doc)."""
    n = arm.n
    if len(joint_names) != n:
        raise ValueError(f"joint_names: expected {n}, got {len(joint_names)}")
    lengths, masses, fractions, inertias = (
        arm.link_lengths,
        arm.link_masses,
        arm.com_fractions,
        arm.link_inertias,
    )
    robot = ET.Element("robot", name=name)
    ET.SubElement(robot, "link", name="world")
    parent, at = "world", 0.0
    for i in range(n):
        link = f"link{i + 1}"
        limited = lower is not None and upper is not None and len(lower) == n
        joint = ET.SubElement(
            robot, "joint", name=joint_names[i], type="revolute" if limited else "continuous"
        )
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=link)
        ET.SubElement(joint, "origin", xyz=f"{_f(at)} 0 0", rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz="0 0 1")
        lim = {"velocity": _f(VELOCITY_LIMIT)}
        if torque_limits is not None and len(torque_limits) == n:
            lim["effort"] = _f(torque_limits[i])
        if limited:
            lim.update(lower=_f(lower[i]), upper=_f(upper[i]))
        if limited or "effort" in lim:
            lim.setdefault("effort", _f(1e6))
            ET.SubElement(joint, "limit", **lim)
        body = ET.SubElement(robot, "link", name=link)
        length, m, inertia = float(lengths[i]), float(masses[i]), float(inertias[i])
        r = float(fractions[i]) * length
        inertial = ET.SubElement(body, "inertial")
        ET.SubElement(inertial, "origin", xyz=f"{_f(r)} 0 0", rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_f(m))
        ET.SubElement(
            inertial, "inertia",
            ixx=_f(0.5 * m * radius**2), ixy="0", ixz="0", iyy=_f(inertia), iyz="0", izz=_f(inertia),
        )  # fmt: skip
        for kind in ("visual", "collision"):
            el = ET.SubElement(body, kind)
            # a cylinder's axis is its z: turned onto the link's x
            ET.SubElement(el, "origin", xyz=f"{_f(length / 2)} 0 0", rpy=f"0 {_f(math.pi / 2)} 0")
            geom = ET.SubElement(el, "geometry")
            ET.SubElement(geom, "cylinder", radius=_f(radius), length=_f(length))
        parent, at = link, length
    tip = ET.SubElement(robot, "joint", name="end_effector_joint", type="fixed")
    ET.SubElement(tip, "parent", link=parent)
    ET.SubElement(tip, "child", link="end_effector")
    ET.SubElement(tip, "origin", xyz=f"{_f(at)} 0 0", rpy="0 0 0")
    ET.SubElement(robot, "link", name="end_effector")
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _vec(el, attr: str, default: str = "0 0 0") -> np.ndarray:
    text = default if el is None else el.get(attr, default)
    try:
        v = np.array([float(x) for x in text.split()])
    except ValueError as exc:
        raise UrdfError(f"{attr}={text!r}: not three numbers") from exc
    if v.shape != (3,):
        raise UrdfError(f"{attr}={text!r}: not three numbers")
    return v


def urdf_is_planar(source: str | Path) -> bool:
    """Whether a URDF (a path or ``package://`` URI) is a planar arm's: every joint's
    frame unrotated about x and y and in the x-y plane, every movable joint turning about
    z.  Such a URDF is read by :func:`planar_arm_from_urdf` (which says what else it
    needs); any other is a spatial arm's.  UrdfError if it cannot be read as XML."""
    from arm_sim.robot_files import RobotFileError, resolve

    try:
        path = resolve(source)
        robot = ET.fromstring(path.read_text())
    except (RobotFileError, OSError) as exc:
        raise UrdfError(f"cannot read it ({exc})") from exc
    except ET.ParseError as exc:
        raise UrdfError(f"not XML: {exc}") from exc
    for j in robot.findall("joint"):
        origin = j.find("origin")
        xyz, rpy = _vec(origin, "xyz"), _vec(origin, "rpy")
        if abs(xyz[2]) > TOL or abs(rpy[0]) > TOL or abs(rpy[1]) > TOL:
            return False
        if j.get("type") != "fixed":
            axis = _vec(j.find("axis"), "xyz", "1 0 0")
            if np.abs(axis[:2]).max() > TOL:
                return False
    return True


def planar_arm_from_urdf(source: str | Path) -> PlanarUrdf:
    """The arm of a URDF file (a path) or text (see the module doc); UrdfError if the
    URDF is not a planar arm of revolute joints about z with links along x."""
    text = str(source)
    if not text.lstrip().startswith("<"):
        path = Path(text)
        try:
            text = path.read_text()
        except OSError as exc:
            raise UrdfError(f"{path}: cannot read ({exc.strerror})") from exc
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UrdfError(f"not XML: {exc}") from exc
    if robot.tag != "robot":
        raise UrdfError(f"the root element is <{robot.tag}>, not <robot>")
    links = {el.get("name"): el for el in robot.findall("link")}
    joints = robot.findall("joint")
    children: dict[str, list] = {}
    parents = set()
    for j in joints:
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None:
            raise UrdfError(f"joint {j.get('name')!r}: no parent or child")
        children.setdefault(p.get("link"), []).append(j)
        parents.add(c.get("link"))
    roots = [name for name in links if name not in parents]
    if len(roots) != 1:
        raise UrdfError(f"expected one root link, found {roots}")
    out = PlanarUrdf([], [], [], [], [], [], [], [])
    link, prev_len = roots[0], None
    while True:
        below = children.get(link, [])
        if len(below) > 1:
            names = [j.get("name") for j in below]
            raise UrdfError(f"link {link!r} branches into joints {names}: not a serial chain")
        if not below:
            if out.joint_names:
                raise UrdfError(
                    f"link {link!r} ends the chain without a fixed tip frame: the last link's "
                    "length is the x of a fixed joint to an end-effector frame"
                )
            raise UrdfError("no joint below the root link")
        j = below[0]
        name, kind = j.get("name"), j.get("type")
        origin = j.find("origin")
        xyz, rpy = _vec(origin, "xyz"), _vec(origin, "rpy")
        if np.abs(rpy).max() > TOL:
            raise UrdfError(
                f"joint {name!r}: origin rpy {rpy.tolist()}: the frames must not rotate"
            )
        if abs(xyz[1]) > TOL or abs(xyz[2]) > TOL:
            raise UrdfError(
                f"joint {name!r}: origin {xyz.tolist()} is off the link's x axis "
                "(the links must lie along x, in the x-y plane)"
            )
        if prev_len is None and abs(xyz[0]) > TOL:
            raise UrdfError(f"joint {name!r}: the first joint must be at the root's origin")
        if prev_len is not None:
            if xyz[0] <= 0.0:
                raise UrdfError(f"joint {name!r}: the link before it has length {xyz[0]} <= 0")
            out.link_lengths.append(float(xyz[0]))
        if kind == "fixed":
            if prev_len is None:
                raise UrdfError(f"joint {name!r}: a fixed joint before the first revolute one")
            break  # the tip frame
        if kind not in ("revolute", "continuous"):
            raise UrdfError(f"joint {name!r} is {kind}: only revolute joints about z")
        axis = _vec(j.find("axis"), "xyz", "1 0 0")
        if np.linalg.norm(axis - [0.0, 0.0, 1.0]) > TOL:
            raise UrdfError(f"joint {name!r}: axis {axis.tolist()} is not +z: the arm is planar")
        lim = j.find("limit")
        if lim is not None and "effort" in lim.attrib:
            out.effort.append(float(lim.get("effort")))
        if kind == "revolute" and lim is not None and "lower" in lim.attrib:
            out.lower.append(float(lim.get("lower")))
            out.upper.append(float(lim.get("upper", "0")))
        child = j.find("child").get("link")
        body = links.get(child)
        inertial = None if body is None else body.find("inertial")
        if inertial is None:
            raise UrdfError(f"link {child!r}: no inertial (mass, centre of mass, inertia)")
        c_xyz = _vec(inertial.find("origin"), "xyz")
        if abs(c_xyz[1]) > TOL or abs(c_xyz[2]) > TOL:
            raise UrdfError(
                f"link {child!r}: centre of mass {c_xyz.tolist()} is off the link's axis"
            )
        mass = inertial.find("mass")
        tensor = inertial.find("inertia")
        if mass is None or tensor is None:
            raise UrdfError(f"link {child!r}: the inertial lacks its mass or inertia")
        out.link_masses.append(float(mass.get("value")))
        out.com_fractions.append(float(c_xyz[0]))  # a distance until the length is known
        out.link_inertias.append(float(tensor.get("izz")))
        out.joint_names.append(name)
        link, prev_len = child, 0.0
    n = len(out.joint_names)
    for i in range(n):
        out.com_fractions[i] /= out.link_lengths[i]
    if len(out.lower) not in (0, n):
        raise UrdfError("some joints have position limits and others not: all or none")
    if len(out.effort) not in (0, n):
        out.effort.clear()  # partial effort limits: not a torque_limits vector
    return out
