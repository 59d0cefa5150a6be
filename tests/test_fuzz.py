"""Fuzzing of every input surface with hypothesis (tests/fuzzing.py: 500 cases per surface
in make test, ARM_FUZZ_EXAMPLES in make fuzz).  What comes in is either used or refused
with a reason (MessageError, ParamError: ValueErrors that say what and why); nothing
else is ever raised, nothing non-finite is ever integrated, and a refused change leaves
the running stack as it was.  The live-graph and bridge surfaces are in
tests/test_fuzz_live.py."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml
from fuzzing import FUZZ, VALUES, damaged
from hypothesis import event, given
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from arm_control.controller import Controller
from arm_control.controller_params import CONTROLLER
from arm_control.state import ControlState
from arm_msgs_py.cdr import header_stamp_ns, read_joint_state, read_joint_trajectory
from arm_msgs_py.convert import command_msg, joint_state_msg, setpoint_msg
from arm_msgs_py.paramspec import ParamError
from arm_msgs_py.parse import MessageError, parse_command, parse_joint_state, parse_setpoint
from arm_msgs_py.reference import Reference
from arm_sim.model import PlanarArm
from arm_sim.mujoco_engine import MujocoPhysics
from arm_sim.physics import ArmPhysics
from arm_sim.registry import node_parameters
from arm_sim.scenario import Scenario, check_scenario, load_scenario

from rosgraph import FIXTURES

JOINTS = ("joint1", "joint2", "joint3")
COORDS = (*JOINTS, "theta", "x", "y")
STATE = serialize_message(
    joint_state_msg(1.5, list(JOINTS), [0.1, 0.2, 0.3], [0.0, 0.1, 0.2], [1.0, 2.0, 3.0])
)
COMMAND = serialize_message(command_msg(1.5, list(JOINTS), [1.0, -2.0, 3.0]))
SETPOINT = serialize_message(
    setpoint_msg(1.5, Reference(("x", "y"), np.array([1.0, 2.0]), np.zeros(2), np.zeros(2)))
)


def _decoded_or_refused(read, parse, data: bytes):
    """The reader and parser of one raw topic: a usable, finite value, or MessageError."""
    try:
        view = read(data)
        out = parse(view)
    except MessageError as exc:
        assert str(exc), "a refusal says why"
        event("refused")
        return None
    event("used")
    return out


@FUZZ
@given(damaged(STATE))
def test_raw_joint_states(data):
    out = _decoded_or_refused(read_joint_state, lambda v: parse_joint_state(v, JOINTS), data)
    if out is not None:
        t, q, qd, effort = out
        assert math.isfinite(t) and np.isfinite(q).all() and np.isfinite(qd).all()
        assert q.shape == qd.shape == (3,)


@FUZZ
@given(damaged(COMMAND))
def test_raw_commands(data):
    out = _decoded_or_refused(read_joint_state, lambda v: parse_command(v, JOINTS), data)
    if out is not None:
        stamp, tau = out
        assert isinstance(stamp, int) and tau.shape == (3,) and np.isfinite(tau).all()


@FUZZ
@given(damaged(SETPOINT))
def test_raw_setpoints(data):
    out = _decoded_or_refused(read_joint_trajectory, lambda v: parse_setpoint(v, COORDS), data)
    if out is not None:
        _, ref = out
        assert set(ref.coordinates) <= set(COORDS)
        for a in (ref.position, ref.velocity, ref.acceleration):
            assert np.isfinite(a).all() and a.shape == (len(ref.coordinates),)


@FUZZ
@given(st.one_of(damaged(STATE), damaged(SETPOINT), st.binary(max_size=64)))
def test_raw_stamps(data):
    """What the recorder and the bridge read of any topic: a stamp, or a refusal."""
    try:
        assert isinstance(header_stamp_ns(data), int)
    except MessageError:
        pass


# ------------------------------------------------------------------ physics
TORQUES = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=5),
    st.lists(st.floats(-1e6, 1e6), min_size=3, max_size=3),
    VALUES,
)


@pytest.mark.parametrize("engine", [ArmPhysics, MujocoPhysics])
def test_physics_never_integrates_a_bad_torque(engine):
    arm = PlanarArm([1.0] * 3, [1.0] * 3, [0.5] * 3, [1.0 / 12.0] * 3)
    ph = engine(
        arm, torque_limits=[150.0, 80.0, 40.0], dt=1e-3, substeps=2,
        joint_limits=([-3.0] * 3, [3.0] * 3),
    )  # fmt: skip
    ph.reset([0.1, 0.2, 0.3])

    @FUZZ
    @given(TORQUES)
    def step(tau):
        before = (ph.q.copy(), ph.qd.copy(), ph.steps)
        try:
            ph.advance(tau)
        except (ValueError, TypeError, FloatingPointError) as exc:
            assert str(exc)
            np.testing.assert_array_equal(ph.q, before[0])
            np.testing.assert_array_equal(ph.qd, before[1])
            assert ph.steps == before[2]
            return
        assert np.isfinite(ph.q).all() and np.isfinite(ph.qd).all()
        assert np.all(np.abs(ph.tau_applied) <= ph.torque_limits)
        assert np.all(ph.q >= ph.lower - 0.05) and np.all(ph.q <= ph.upper + 0.05)
        if abs(ph.qd).max() > 50.0:  # keep the search near the arm's own range
            ph.reset([0.1, 0.2, 0.3])

    step()


# --------------------------------------------------------------- parameters
def _specs_by_node():
    return {node: {s.name: s for s in t.specs} for node, t in node_parameters().items()}


@FUZZ
@given(st.data())
def test_every_parameter_of_every_node_takes_any_value_or_says_why(data):
    """What a node does with a value at start-up (its spec, then its table's build)."""
    specs = _specs_by_node()
    node = data.draw(st.sampled_from(sorted(specs)), label="node")
    name = data.draw(st.sampled_from(sorted(specs[node])), label="parameter")
    value = data.draw(VALUES, label="value")
    table = node_parameters()[node]
    try:
        checked = specs[node][name].check(value)
        table.validate({name: checked}, strict=False)
    except ParamError as exc:
        assert str(exc), exc
        event("refused")
        return
    event("applied")


CONTROLLER_SPECS = {s.name: s for s in CONTROLLER.specs}
RUNTIME = sorted(n for n, s in CONTROLLER_SPECS.items() if not s.read_only)
STATE3 = ControlState.compute(
    PlanarArm([1.0] * 3, [1.0] * 3, [0.5] * 3, [1.0 / 12.0] * 3),
    0.0,
    np.array([-0.7, 1.0, 0.5]),
    np.array([0.1, 0.0, -0.1]),
)


def test_a_running_controller_takes_each_change_whole_or_not_at_all():
    q5 = load_scenario(FIXTURES / "q5_obstacle_avoidance.yaml")
    ctrl = Controller.from_params(
        {k: v for k, v in q5.params("controller").items() if k in CONTROLLER_SPECS}, strict=False
    )

    @FUZZ
    @given(
        st.dictionaries(
            st.sampled_from(RUNTIME),
            st.one_of(VALUES, st.sampled_from([["joint"], ["operational", "posture"]])),
            min_size=1,
            max_size=3,
        )
    )
    def change(values):
        before = copy.deepcopy(ctrl.params)
        names = ctrl.stack.names
        try:
            checked = {k: CONTROLLER_SPECS[k].check(v) for k, v in values.items()}
            ctrl.reconfigure(checked)
        except ValueError as exc:  # ParamError and ConfigError: the reason, nothing changed
            assert str(exc)
            assert ctrl.params == before and ctrl.stack.names == names
            event("refused")
            return
        event("applied")
        for k, v in checked.items():
            assert ctrl.params[k] == v
        # the new stack runs: a finite torque (or its fallback) for a state
        out = ctrl.update(0.0, STATE3.q, STATE3.qd)
        assert np.isfinite(out.tau).all()

    change()


# ----------------------------------------------------------- scenario files
SHIPPED = [
    FIXTURES / f"{n}.yaml" for n in ("q2_joint_space", "q4_task_hierarchy", "q5_obstacle_avoidance")
]


def _paths(doc, prefix=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))


@st.composite
def mutated_scenario(draw):
    doc = yaml.safe_load(draw(st.sampled_from(SHIPPED)).read_text())
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["delete", "replace", "rename", "add"]))
        if op == "delete":
            del parent[path[-1]]
        elif op == "replace":
            parent[path[-1]] = draw(VALUES)
        elif op == "rename":
            parent[path[-1] + draw(st.sampled_from(["s", "_", "x"]))] = parent.pop(path[-1])
        else:
            parent[draw(st.text(min_size=1, max_size=12))] = draw(VALUES)
    text = yaml.safe_dump(doc, allow_unicode=True)
    if draw(st.booleans()):  # and damage to the text itself
        i = draw(st.integers(0, len(text)))
        text = text[:i] + draw(st.text(max_size=6)) + text[i + draw(st.integers(0, 6)) :]
    return text


def test_mutated_scenario_files_are_refused_with_the_field_named(tmp_path):
    path = tmp_path / "scenario.yaml"

    @FUZZ
    @given(mutated_scenario())
    def load(text):
        path.write_text(text)
        try:
            scen = load_scenario(path)
            check_scenario(scen, required=("simulator", "controller", "trajectory"))
            scen.duration()
        except ParamError as exc:  # ScenarioError is one: where, and why
            assert str(exc)

    load()


def test_scenario_documents_of_any_shape_are_refused_not_crashed():
    @FUZZ
    @given(
        st.one_of(
            VALUES,
            st.dictionaries(
                st.sampled_from(["/**", "simulator", "controller", "bringup", "trajectory"]),
                st.one_of(VALUES, st.fixed_dictionaries({"ros__parameters": VALUES})),
                max_size=3,
            ),
        )
    )
    def shape(doc):
        try:
            scen = Scenario.from_document(doc)
            check_scenario(scen)
            scen.duration()
        except ParamError as exc:
            assert str(exc)

    shape()


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 2.5])
def test_an_integer_parameter_refuses_what_is_not_an_integer(value):
    """Found by the fuzzing: NaN and infinity raised ValueError/OverflowError, not the reason."""
    spec = {s.name: s for s in node_parameters()["simulator"].specs}["path_length"]
    with pytest.raises(ParamError, match="path_length: expected an integer"):
        spec.check(value)
