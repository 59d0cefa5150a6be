"""Physics: energy, power balance, a closed-form pendulum, friction and limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm_sim.model import PlanarArm
from arm_sim.physics import ArmPhysics, Friction

from conftest import random_arm, seed_arm

STEP = {"dt": 1e-3, "substeps": 2}  # the control period and its RK4 substeps


def test_energy_is_conserved_in_free_motion_without_friction():
    """10 s of chaotic triple-pendulum motion: RK4 at 1 ms keeps E to ~1e-7 relative."""
    phys = ArmPhysics(seed_arm(), dt=1e-3, substeps=2)
    phys.reset([0.3, -0.5, 1.0], [0.5, -1.0, 2.0])
    e0 = phys.energy()
    scale = abs(e0) + phys.arm.kinetic_energy(phys.state().q, phys.state().qd) + 1.0
    worst = 0.0
    for _ in range(10000):
        phys.step(np.zeros(3))
        worst = max(worst, abs(phys.energy() - e0))
    assert phys.t == pytest.approx(10.0)
    assert worst / scale < 1e-6, f"energy drift {worst:.3e} J of {scale:.3f} J"


def test_power_balance_with_torque_and_friction(rng):
    """dE/dt = tau . qd - tau_f . qd, integrated over 2 s (trapezoid at 1 ms)."""
    arm = random_arm(rng, 3)
    friction = Friction.create(
        3,
        viscous=[0.2, 0.1, 0.05],
        coulomb=[0.3, 0.2, 0.1],
        static=[0.5, 0.3, 0.15],
        stiction_velocity=0.05,
    )
    phys = ArmPhysics(arm, friction, dt=1e-3, substeps=4)
    phys.reset([0.2, 0.4, -0.3], [0.0, 0.5, -0.5])
    tau = np.array([2.0, -1.0, 0.5])
    e0 = phys.energy()
    s = phys.state()
    p_prev = tau @ s.qd - s.tau_friction @ s.qd
    work = 0.0
    dissipated = 0.0
    for _ in range(2000):
        s = phys.step(tau)
        p = tau @ s.qd - s.tau_friction @ s.qd
        work += 0.5 * (p_prev + p) * phys.dt
        p_prev = p
        dissipated += s.tau_friction @ s.qd * phys.dt
    assert dissipated > 0.01  # friction did real work
    assert phys.energy() - e0 == pytest.approx(work, rel=1e-4, abs=1e-5)


def test_friction_only_dissipates_energy():
    friction = Friction.create(3, viscous=0.5, coulomb=0.4, static=0.6)
    phys = ArmPhysics(
        PlanarArm([1.0] * 3, [1.0] * 3, [0.5] * 3, [0.1] * 3, gravity=0.0), friction, **STEP
    )
    phys.reset([0.0, 0.0, 0.0], [3.0, -2.0, 1.0])
    energies = [phys.energy()]
    for _ in range(3000):
        phys.step(np.zeros(3))
        energies.append(phys.energy())
    assert np.all(np.diff(energies) <= 1e-12)
    assert energies[-1] < 0.7 * energies[0]  # and it is a real loss, not rounding


@pytest.mark.parametrize("amplitude_deg", [5.0, 60.0, 120.0])
def test_pendulum_period_matches_the_closed_form(amplitude_deg):
    """A point-mass pendulum (com fraction 1, no inertia): T = 4 sqrt(l/g) K(sin(a/2))."""
    length, g = 0.8, 9.81
    arm = PlanarArm([length], [1.3], [1.0], [0.0], gravity=g)
    a = math.radians(amplitude_deg)
    k = math.sin(a / 2)
    # complete elliptic integral of the first kind by the arithmetic-geometric mean
    x, y = 1.0, math.sqrt(1 - k * k)
    while abs(x - y) > 1e-15:
        x, y = (x + y) / 2, math.sqrt(x * y)
    period = 4 * math.sqrt(length / g) * (math.pi / (2 * x))
    dt = 1e-3
    phys = ArmPhysics(arm, dt=dt, substeps=2)
    hanging = -math.pi / 2
    phys.reset([hanging + a])
    # time the first two upward zero crossings of the velocity (interpolated)
    crossings = []
    prev = phys.state()
    while len(crossings) < 2 and phys.t < 5 * period:
        cur = phys.step([0.0])
        if prev.qd[0] < 0.0 <= cur.qd[0]:
            frac = -prev.qd[0] / (cur.qd[0] - prev.qd[0])
            crossings.append(prev.t + frac * dt)
        prev = cur
    assert crossings[1] - crossings[0] == pytest.approx(period, rel=1e-5)


def test_stiction_gives_a_break_away_peak():
    f = Friction.create(
        1, viscous=0.01, coulomb=0.2, static=0.5, stribeck_velocity=0.1, stiction_velocity=0.005
    )
    v = np.linspace(1e-4, 2.0, 4000)
    tau = np.array([f.torques([x])[0] for x in v])
    peak = tau.argmax()
    assert 0 < peak < len(v) - 1
    assert tau[peak] > 0.45  # near F_s
    assert f.torques([2.0])[0] == pytest.approx(0.2 + 0.01 * 2.0, rel=1e-3)  # Coulomb + viscous
    assert f.torques([-0.3])[0] == pytest.approx(-f.torques([0.3])[0])
    assert f.torques([0.0])[0] == 0.0


def test_torque_limits_saturate_and_are_reported():
    phys = ArmPhysics(seed_arm(), torque_limits=[10.0, 5.0, 2.0], **STEP)
    phys.reset(np.zeros(3))
    s = phys.step([20.0, -3.0, -7.0])
    np.testing.assert_allclose(s.tau_applied, [10.0, -3.0, -2.0])
    assert s.saturated == (True, False, True)


@pytest.mark.parametrize(
    "bad", [[float("nan"), 0.0, 0.0], [0.0, float("inf"), 0.0], [1.0, 2.0], "x"]
)
def test_non_finite_or_malformed_torque_is_never_integrated(bad):
    phys = ArmPhysics(seed_arm(), **STEP)
    before = phys.reset([0.1, 0.2, 0.3], [0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="tau"):
        phys.step(bad)
    after = phys.state()
    np.testing.assert_array_equal(after.q, before.q)
    np.testing.assert_array_equal(after.qd, before.qd)
    assert phys.steps == 0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"torque_limits": [1.0, -1.0, 1.0]}, "torque_limits"),
        ({"torque_limits": [1.0, 1.0]}, "torque_limits"),
    ],
)
def test_bad_physics_arguments(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ArmPhysics(seed_arm(), **(STEP | kwargs))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"viscous": -1.0}, "viscous"),
        ({"coulomb": [0.1, float("nan"), 0.1]}, "coulomb"),
        ({"coulomb": 0.5, "static": 0.2}, "static"),
        ({"stiction_velocity": 0.0}, "stiction_velocity"),
        ({"viscous": [0.1, 0.1]}, "viscous"),
    ],
)
def test_bad_friction_arguments(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Friction.create(3, **kwargs)


def test_time_does_not_accumulate_rounding():
    phys = ArmPhysics(seed_arm(), **STEP)
    phys.reset(np.zeros(3), t=2.0)
    for _ in range(1000):
        phys.step(np.zeros(3))
    assert phys.t == 3.0
