"""Typed parameter values: one frozen dataclass per parameter table, generated from its specs.

As generate_parameter_library turns a node's YAML table into a C++ struct, a
:class:`~arm_msgs_py.paramspec.NodeParameters` turns its specs into a frozen dataclass
(:func:`values_class`): one field per parameter, typed from its spec (``double`` ->
``float``, ``integer_array`` -> ``tuple[int, ...]``, ...), dotted names nested
(``arm.link_lengths`` is ``values.arm.link_lengths``).  A node reads its parameters as
attributes of such a value, never by string keys; a change makes a new value.  Arrays
are tuples, so nothing a node holds can be changed behind its back.
"""

from __future__ import annotations

import keyword
from collections.abc import Iterable, Mapping
from dataclasses import fields, is_dataclass, make_dataclass
from typing import Any

__all__ = ["as_flat", "make_values", "values_class"]

_SCALAR = {"bool": bool, "integer": int, "double": float, "string": str}


def _python_type(type_name: str) -> Any:
    if type_name.endswith("_array"):
        return tuple[_SCALAR[type_name[: -len("_array")]], ...]
    return _SCALAR[type_name]


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.replace(".", "_").split("_") if part)


def values_class(node: str, specs: Iterable[Any]) -> type:
    """The frozen dataclass of a table's values (``specs``: ParamSpecs; nested for dotted
    names).  ValueError for a name that cannot be an attribute, or that is both a value
    and a group (``a`` and ``a.b``)."""
    return _group_class(_camel(node) + "Params", [(s.name.split("."), s) for s in specs])


def _group_class(cls_name: str, items: list[tuple[list[str], Any]]) -> type:
    leaves: dict[str, Any] = {}
    groups: dict[str, list[tuple[list[str], Any]]] = {}
    for parts, spec in items:
        head = parts[0]
        if not head.isidentifier() or keyword.iskeyword(head):
            raise ValueError(f"{spec.name}: {head!r} cannot name an attribute")
        if len(parts) == 1:
            leaves[head] = spec
        else:
            groups.setdefault(head, []).append((parts[1:], spec))
    both = sorted(set(leaves) & set(groups))
    if both:
        raise ValueError(f"{cls_name}: {both} both a parameter and a group of parameters")
    spec_fields = [(name, _python_type(spec.type)) for name, spec in leaves.items()]
    group_fields = [
        (name, _group_class(cls_name[: -len("Params")] + _camel(name) + "Params", sub))
        for name, sub in groups.items()
    ]
    cls = make_dataclass(cls_name, [*spec_fields, *group_fields], frozen=True, slots=True)
    cls.__doc__ = "Parameter values: " + ", ".join(sorted(leaves) + sorted(groups))
    return cls


def make_values(cls: type, flat: Mapping[str, Any], prefix: str = "") -> Any:
    """A ``cls`` value of checked values by dotted name (arrays become tuples); KeyError
    for a missing parameter."""
    kwargs = {}
    for f in fields(cls):
        name = prefix + f.name
        if is_dataclass(f.type) and isinstance(f.type, type):
            kwargs[f.name] = make_values(f.type, flat, name + ".")
        else:
            v = flat[name]
            kwargs[f.name] = tuple(v) if isinstance(v, (list, tuple)) else v
    return cls(**kwargs)


def as_flat(values: Any, prefix: str = "") -> dict[str, Any]:
    """The dotted-name mapping of a values object (arrays as lists, as ROS gives them)."""
    out: dict[str, Any] = {}
    for f in fields(values):
        v = getattr(values, f.name)
        if is_dataclass(v):
            out.update(as_flat(v, prefix + f.name + "."))
        else:
            out[prefix + f.name] = list(v) if isinstance(v, tuple) else v
    return out
