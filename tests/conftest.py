"""Shared fixtures: seeded random arms and states."""

from __future__ import annotations

import numpy as np
import pytest

from arm_sim.model import PlanarArm


def random_arm(rng: np.random.Generator, n: int, gravity: float = 9.81) -> PlanarArm:
    """A physically plausible random N-link arm."""
    lengths = rng.uniform(0.3, 1.5, n)
    masses = rng.uniform(0.5, 3.0, n)
    fractions = rng.uniform(0.1, 0.9, n)
    inertias = masses * lengths**2 * rng.uniform(0.02, 0.12, n)
    return PlanarArm(lengths, masses, fractions, inertias, gravity)


def seed_arm() -> PlanarArm:
    """The assignment's three-link arm as the scenarios use it (1 m, 1 kg uniform rods)."""
    return PlanarArm([1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [0.5, 0.5, 0.5], [1.0 / 12.0] * 3)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture
def ros_node(monkeypatch):
    """An rclpy node in the test process, on the test run's domain."""
    import rclpy

    from rosgraph import domain_id

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id()))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init()
    node_ = rclpy.create_node("test_probe")
    try:
        yield node_
    finally:
        node_.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture(scope="session", autouse=True)
def no_leftover_processes():
    """Whatever a failing test left running is stopped at the end of the session."""
    yield
    from rosgraph import STARTED, stop_all

    stop_all(*[p for p in STARTED if p.p.poll() is None])


@pytest.fixture(scope="session")
def q5_bag(tmp_path_factory):
    """Q5 run through the graph (separate processes, lockstep) and recorded, once per session."""
    from rosgraph import bringup

    bag = tmp_path_factory.mktemp("q5") / "bag"
    res = bringup("q5_obstacle_avoidance", "--separate", "--record", str(bag))
    assert res.returncode == 0, res.stdout + res.stderr
    return bag
