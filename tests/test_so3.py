"""Rotation vectors (arm_control.so3) against Pinocchio's exp3/log3, which do not share
their code."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from arm_control import so3


def rotation_vectors(rng, k=50):
    for _ in range(k):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        for angle in (rng.uniform(0, math.pi), 1e-10, math.pi - 1e-9, math.pi):
            yield axis * angle


def test_exp_and_log_are_pinocchios_and_inverse(rng):
    for r in rotation_vectors(rng):
        R = so3.exp(r)
        np.testing.assert_allclose(R, pin.exp3(r), atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        back = so3.log(R)
        np.testing.assert_allclose(so3.exp(back), R, atol=1e-9)
        assert np.linalg.norm(back) <= math.pi + 1e-12
        if np.linalg.norm(r) < math.pi - 1e-6:
            np.testing.assert_allclose(back, r, atol=1e-9)
            np.testing.assert_allclose(back, pin.log3(R), atol=1e-9)


def test_the_orientation_error_takes_the_frame_to_the_goal(rng):
    for _ in range(20):
        r, r_des = rng.normal(size=3), rng.normal(size=3)
        e = so3.orientation_error(r_des, r)
        np.testing.assert_allclose(so3.exp(e) @ so3.exp(r), so3.exp(r_des), atol=1e-10)
    assert np.allclose(so3.orientation_error([0.1, 0.2, 0.3], [0.1, 0.2, 0.3]), 0.0)
    # a small rotation about world z: the error is that rotation
    np.testing.assert_allclose(
        so3.orientation_error([0.0, 0.0, 0.01], [0.0, 0.0, 0.0]), [0.0, 0.0, 0.01], atol=1e-15
    )


def test_the_error_is_not_a_difference_of_rotation_vectors():
    # two orientations a small turn apart across pi: their vectors are far apart
    a = np.array([0.0, 0.0, math.pi - 0.01])
    b = np.array([0.0, 0.0, -(math.pi - 0.01)])
    np.testing.assert_allclose(so3.orientation_error(b, a), [0.0, 0.0, 0.02], atol=1e-12)
