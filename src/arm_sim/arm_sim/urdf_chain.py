"""A URDF's joints as a fixed-base tree: read, checked (a floating base, a closed loop,
undeclared links, several roots are refused with the reason) and walked along a chain.
Standard library only; :class:`arm_sim.spatial_arm.SpatialArm` builds its model on it."""

from __future__ import annotations

import xml.etree.ElementTree as ET

__all__ = ["MOVABLE", "UrdfChainError", "chain", "child_link", "is_ancestor", "urdf_joints"]

MOVABLE = ("revolute", "continuous", "prismatic")


class UrdfChainError(ValueError):
    """A URDF this model cannot take, or names that are not in it; the message says why."""


def urdf_joints(text: str) -> list[dict]:
    """The joints of a URDF document (name, type, parent, child, mimic), checked for a
    fixed-base tree (UrdfChainError with the reason)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UrdfChainError(f"not a URDF document: {exc}") from exc
    if root.tag != "robot":
        raise UrdfChainError(f"not a URDF document: the root element is <{root.tag}>, not <robot>")
    links = [link.get("name") for link in root.findall("link")]
    joints = []
    for j in root.findall("joint"):
        mimic = j.find("mimic")
        joints.append(
            {
                "name": j.get("name"),
                "type": j.get("type"),
                "parent": j.find("parent").get("link") if j.find("parent") is not None else None,
                "child": j.find("child").get("link") if j.find("child") is not None else None,
                "mimic": mimic.get("joint") if mimic is not None else None,
            }
        )
    floating = [j["name"] for j in joints if j["type"] in ("floating", "planar")]
    if floating:
        raise UrdfChainError(
            f"joints {floating} are floating or planar: a floating base is not a fixed-base "
            "arm (fix the base to the world, or leave those joints out)"
        )
    unknown = [j["name"] for j in joints if j["type"] not in (*MOVABLE, "fixed")]
    if unknown:
        raise UrdfChainError(f"joints {unknown}: unknown joint type(s)")
    undeclared = [
        f"{j['name']}: {end} link {j[end]!r}"
        for j in joints
        for end in ("parent", "child")
        if j[end] not in links
    ]
    if undeclared:
        raise UrdfChainError(f"links not declared: {undeclared}")
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j["child"], []).append(j["name"])
    loops = {link: js for link, js in children.items() if len(js) > 1}
    if loops:
        raise UrdfChainError(
            f"a closed loop: links {sorted(loops)} are each the child of several joints "
            f"({loops}); a serial arm is a tree"
        )
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        raise UrdfChainError(f"expected one root link, found {roots}")
    return joints


def is_ancestor(model, a: int, b: int) -> bool:
    """Whether joint ``a`` is on the path from the root to joint ``b`` (and not ``b``)."""
    j = model.parents[b]
    while j > 0:
        if j == a:
            return True
        j = model.parents[j]
    return False


def chain(model, j: int) -> list[int]:
    out = []
    while j > 0:
        out.append(j)
        j = model.parents[j]
    return out[::-1]


def child_link(joints: list[dict], name: str) -> str:
    for j in joints:
        if j["name"] == name:
            return j["child"]
    raise UrdfChainError(f"no joint {name!r}")
