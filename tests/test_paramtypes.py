"""Each parameter table gives a typed, frozen dataclass of its values (arm_msgs_py.paramtypes),
as generate_parameter_library gives a struct."""

from __future__ import annotations

import dataclasses
import typing

import pytest

from arm_msgs_py.paramspec import NodeParameters, ParamSpec
from arm_msgs_py.paramtypes import as_flat, make_values, values_class

SPECS = (
    ParamSpec("mode", "string", "lockstep", "how it runs", choices=("lockstep", "realtime")),
    ParamSpec("dt", "double", 0.001, "step [s]", low=1e-6),
    ParamSpec("wait", "integer", 1, "subscribers"),
    ParamSpec("arm.link_lengths", "double_array", [1.0, 1.0], "[m]"),
    ParamSpec("arm.joints.names", "string_array", ["a", "b"], "names"),
    ParamSpec("record", "bool", False, "record"),
)


def test_values_are_typed_nested_frozen_and_round_trip():
    table = NodeParameters("my_node", SPECS)
    v = table.values(table.check({"dt": 0.002, "arm.link_lengths": [0.5, 0.25]}))
    assert type(v).__name__ == "MyNodeParams"
    assert (v.mode, v.dt, v.wait, v.record) == ("lockstep", 0.002, 1, False)
    assert v.arm.link_lengths == (0.5, 0.25) and v.arm.joints.names == ("a", "b")
    hints = typing.get_type_hints(type(v))
    assert hints["dt"] is float and hints["wait"] is int and hints["record"] is bool
    assert hints["mode"] is str
    assert typing.get_type_hints(type(v.arm))["link_lengths"] == tuple[float, ...]
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.dt = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.arm.link_lengths = (1.0,)
    assert as_flat(v) == table.check({"dt": 0.002, "arm.link_lengths": [0.5, 0.25]})
    # a change is a new value
    w = table.values({**as_flat(v), "mode": "realtime"})
    assert (v.mode, w.mode) == ("lockstep", "realtime") and w.arm == v.arm


def test_a_missing_value_and_an_unnamable_parameter_are_refused():
    cls = values_class("n", SPECS)
    with pytest.raises(KeyError):
        make_values(cls, {"mode": "lockstep"})
    with pytest.raises(ValueError, match="cannot name an attribute"):
        values_class("n", (ParamSpec("a.class", "bool", True, "x"),))
    with pytest.raises(ValueError, match="both a parameter and a group"):
        values_class("n", (ParamSpec("a", "bool", True, "x"), ParamSpec("a.b", "bool", True, "")))


def test_every_node_table_of_the_product_has_its_values_class():
    from importlib.metadata import entry_points

    tables = [ep.load() for ep in entry_points(group="arm.parameters")]
    assert {t.node for t in tables} >= {"simulator", "controller", "trajectory", "recorder"}
    for t in tables:
        v = t.values(t.check({}))
        assert as_flat(v) == t.check({}), t.node
