"""PlanarArm checked against independent computations.

A controller that uses the same wrong model would still track perfectly, so the
model is tested on its own: finite differences of independently written
kinematics, the Lagrangian built from link velocities, and energies.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm_sim.model import PlanarArm

from conftest import random_arm, seed_arm

EPS = 1e-6


def ref_points(arm: PlanarArm, q: np.ndarray):
    """Independent forward kinematics: joint positions, COM positions, link angles."""
    joints = [np.zeros(2)]
    coms = []
    angles = []
    phi = 0.0
    for i in range(arm.n):
        phi += q[i]
        e = np.array([math.cos(phi), math.sin(phi)])
        coms.append(joints[-1] + arm.com_fractions[i] * arm.link_lengths[i] * e)
        joints.append(joints[-1] + arm.link_lengths[i] * e)
        angles.append(phi)
    return np.array(joints), np.array(coms), np.array(angles)


def ref_kinetic_energy(arm: PlanarArm, q: np.ndarray, qd: np.ndarray) -> float:
    """T = sum 1/2 m_i |v_i|^2 + 1/2 I_i w_i^2 with v_i by central differences of COMs."""
    _, c_plus, a_plus = ref_points(arm, q + EPS * qd)
    _, c_minus, a_minus = ref_points(arm, q - EPS * qd)
    v = (c_plus - c_minus) / (2 * EPS)
    w = (a_plus - a_minus) / (2 * EPS)
    return float(
        0.5 * np.sum(arm.link_masses * np.sum(v**2, axis=1))
        + 0.5 * np.sum(arm.link_inertias * w**2)
    )


def ref_potential(arm: PlanarArm, q: np.ndarray) -> float:
    _, coms, _ = ref_points(arm, q)
    return float(arm.gravity * np.sum(arm.link_masses * coms[:, 1]))


def fd_jacobian(f, q: np.ndarray) -> np.ndarray:
    cols = []
    for k in range(q.size):
        dq = np.zeros_like(q)
        dq[k] = EPS
        cols.append((f(q + dq) - f(q - dq)) / (2 * EPS))
    return np.stack(cols, axis=-1)


def states(n: int, rng: np.random.Generator, count: int = 5):
    for _ in range(count):
        yield rng.uniform(-math.pi, math.pi, n), rng.uniform(-2.0, 2.0, n)


@pytest.mark.parametrize("n", range(1, 7))
def test_forward_kinematics_matches_independent_points(n, rng):
    arm = random_arm(rng, n)
    for q, _ in states(n, rng):
        joints, _, angles = ref_points(arm, q)
        X = arm.forward_kinematics(q)
        assert X[0] == pytest.approx(angles[-1], abs=1e-12)
        np.testing.assert_allclose(X[1:], joints[-1], atol=1e-12)
        np.testing.assert_allclose(arm.joint_positions(q), joints, atol=1e-12)


def test_seed_forward_kinematics_formula():
    """The assignment's Q1A formulas for x, y, theta on a three-link arm."""
    arm = PlanarArm([0.7, 0.5, 0.3], [1, 1, 1], [0.5] * 3, [0.01] * 3)
    q = np.array([0.3, -0.8, 1.1])
    l1, l2, l3 = 0.7, 0.5, 0.3
    x = l1 * math.cos(q[0]) + l2 * math.cos(q[0] + q[1]) + l3 * math.cos(q.sum())
    y = l1 * math.sin(q[0]) + l2 * math.sin(q[0] + q[1]) + l3 * math.sin(q.sum())
    np.testing.assert_allclose(arm.forward_kinematics(q), [q.sum(), x, y], atol=1e-14)


@pytest.mark.parametrize("n", range(1, 7))
def test_jacobian_matches_finite_differences(n, rng):
    arm = random_arm(rng, n)
    for q, _ in states(n, rng):
        J = arm.jacobian(q)
        assert J.shape == (3, n)
        np.testing.assert_allclose(J, fd_jacobian(arm.forward_kinematics, q), atol=1e-8)


@pytest.mark.parametrize("n", range(1, 7))
def test_jacobian_dot_qdot_matches_finite_differences(n, rng):
    arm = random_arm(rng, n)
    for q, qd in states(n, rng):
        # d/dt (J(q) qd) along q(t) = q + t qd at fixed qd
        fd = (arm.jacobian(q + EPS * qd) - arm.jacobian(q - EPS * qd)) @ qd / (2 * EPS)
        np.testing.assert_allclose(arm.jacobian_dot_qdot(q, qd), fd, atol=1e-7)


@pytest.mark.parametrize("n", range(1, 7))
def test_mass_matrix_is_spd_and_the_hessian_of_kinetic_energy(n, rng):
    arm = random_arm(rng, n)
    for q, _ in states(n, rng):
        A = arm.mass_matrix(q)
        np.testing.assert_allclose(A, A.T, atol=1e-12)
        assert np.linalg.eigvalsh(A).min() > 0.0
        # T(qd) is quadratic: A_jk = T(e_j + e_k) - T(e_j) - T(e_k), T from link velocities
        eye = np.eye(n)
        T = [ref_kinetic_energy(arm, q, eye[j]) for j in range(n)]
        for j in range(n):
            for k in range(n):
                Tjk = ref_kinetic_energy(arm, q, eye[j] + eye[k])
                expected = 2 * T[j] if j == k else Tjk - T[j] - T[k]
                assert A[j, k] == pytest.approx(expected, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("n", range(1, 7))
def test_gravity_is_the_gradient_of_potential_energy(n, rng):
    arm = random_arm(rng, n)
    for q, _ in states(n, rng):
        grad = fd_jacobian(lambda x: np.array([ref_potential(arm, x)]), q)[0]
        np.testing.assert_allclose(arm.gravity_torques(q), grad, atol=1e-6)
        np.testing.assert_allclose(arm.bias_forces(q, np.zeros(n)), grad, atol=1e-6)
        assert arm.potential_energy(q) == pytest.approx(ref_potential(arm, q), abs=1e-12)


@pytest.mark.parametrize("n", range(1, 7))
def test_bias_obeys_lagrange_equations(n, rng):
    """b - g = A-dot qd - dT/dq  (Euler-Lagrange with A checked above)."""
    arm = random_arm(rng, n)
    for q, qd in states(n, rng):
        A_dot = (arm.mass_matrix(q + EPS * qd) - arm.mass_matrix(q - EPS * qd)) / (2 * EPS)
        dT_dq = fd_jacobian(lambda x, qd=qd: np.array([0.5 * qd @ arm.mass_matrix(x) @ qd]), q)[0]
        expected = A_dot @ qd - dT_dq + arm.gravity_torques(q)
        np.testing.assert_allclose(arm.bias_forces(q, qd), expected, atol=1e-6)


def test_terms_agree_with_the_single_methods(rng):
    arm = random_arm(rng, 4)
    q, qd = rng.normal(size=4), rng.normal(size=4)
    t = arm.terms(q, qd)
    np.testing.assert_allclose(t.A, arm.mass_matrix(q))
    np.testing.assert_allclose(t.b, arm.bias_forces(q, qd))
    np.testing.assert_allclose(t.J, arm.jacobian(q))
    np.testing.assert_allclose(t.Jdot_qd, arm.jacobian_dot_qdot(q, qd))
    np.testing.assert_allclose(t.X, arm.forward_kinematics(q))
    np.testing.assert_allclose(t.Xd, arm.jacobian(q) @ qd)
    np.testing.assert_allclose(t.joint_positions, arm.joint_positions(q))
    with pytest.raises(ValueError):
        t.A[0, 0] = 1.0  # read-only: tasks never own or change the state


def test_forward_dynamics_inverts_the_equations_of_motion(rng):
    arm = random_arm(rng, 5)
    q, qd, tau = rng.normal(size=5), rng.normal(size=5), rng.normal(size=5)
    qdd = arm.forward_dynamics(q, qd, tau)
    np.testing.assert_allclose(arm.mass_matrix(q) @ qdd + arm.bias_forces(q, qd), tau, atol=1e-10)


def test_seed_arm_uniform_rod_inertia():
    """Stretched along x, a uniform rod pivoting at its end has m l^2 / 3 about the pivot."""
    arm = seed_arm()
    A = arm.mass_matrix(np.zeros(3))
    assert A[2, 2] == pytest.approx(1.0 / 3.0)
    # whole arm about the base: sum of rods 1/12 + m d^2 at 0.5, 1.5, 2.5 m
    assert A[0, 0] == pytest.approx(3 / 12 + 0.25 + 2.25 + 6.25)


BAD_ARGS = [
    ({"link_lengths": [1.0, -1.0]}, "link_lengths"),
    ({"link_lengths": [1.0, 0.0]}, "link_lengths"),
    ({"link_masses": [1.0, 0.0]}, "link_masses"),
    ({"link_masses": [1.0]}, "link_masses"),
    ({"com_fractions": [0.5, 1.5]}, "com_fractions"),
    ({"link_inertias": [0.1, -0.1]}, "link_inertias"),
    ({"link_lengths": [1.0, float("nan")]}, "link_lengths"),
    ({"link_masses": [1.0, float("inf")]}, "link_masses"),
    ({"gravity": float("nan")}, "gravity"),
    ({"gravity": "down"}, "gravity"),
    ({"link_lengths": []}, "link_lengths"),
    ({"link_lengths": [[1.0, 1.0]]}, "link_lengths"),
]


@pytest.mark.parametrize(("override", "field"), BAD_ARGS)
def test_bad_arguments_raise_a_clear_value_error(override, field):
    kwargs = {
        "link_lengths": [1.0, 1.0],
        "link_masses": [1.0, 1.0],
        "com_fractions": [0.5, 0.5],
        "link_inertias": [0.1, 0.1],
        "gravity": 9.81,
    }
    kwargs.update(override)
    with pytest.raises(ValueError, match=field):
        PlanarArm(**kwargs)


@pytest.mark.parametrize("bad", [[0.1, 0.2], [0.1, float("nan"), 0.3], "abc"])
def test_bad_states_raise(bad):
    arm = seed_arm()
    with pytest.raises(ValueError, match="q"):
        arm.mass_matrix(bad)
    with pytest.raises(ValueError):
        arm.bias_forces([0.0, 0.0, 0.0], bad)


def test_the_planar_arm_is_a_robot_model_and_its_shared_parts_agree(rng):
    """PlanarArm implements the interface the controller and the simulator are written
    against; the interface's own parts (forward dynamics, link segments, names) agree with
    the model's."""
    from arm_sim.robot_model import RobotModel

    arm = PlanarArm([1.0, 0.8, 0.5], [1.0, 2.0, 0.5], [0.5, 0.4, 0.6], [0.1, 0.2, 0.05])
    assert isinstance(arm, RobotModel)
    assert arm.coordinates == ("theta", "x", "y") and arm.joint_names == (
        "joint1",
        "joint2",
        "joint3",
    )
    q, qd, tau = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    qdd = RobotModel.forward_dynamics(arm, q, qd, tau)
    np.testing.assert_allclose(arm.mass_matrix(q) @ qdd + arm.bias_forces(q, qd), tau, atol=1e-9)
    np.testing.assert_allclose(qdd, arm.forward_dynamics(q, qd, tau), atol=1e-9)
    seg = arm.link_segments(q)
    assert seg.shape == (3, 2, 2)
    np.testing.assert_allclose(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1), arm.link_lengths)
    assert jacobian_shape_matches(arm, q)


def jacobian_shape_matches(arm, q) -> bool:
    return arm.jacobian(q).shape == (len(arm.coordinates), arm.n)


def test_a_model_missing_part_of_the_interface_cannot_be_built():
    from arm_sim.robot_model import RobotModel

    class Half(RobotModel):
        n = 1

        def mass_matrix(self, q):
            return np.eye(1)

    with pytest.raises(TypeError, match="abstract"):
        Half()
