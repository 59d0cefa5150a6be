"""The MuJoCo engine: the same arm in MuJoCo, colliding with the obstacles and stopped by
its joint limits (the simulator's ``engine: mujoco``).

:class:`MujocoPhysics` is an :class:`~arm_sim.physics.ArmPhysics` (same state, same
saturation, same per-tick interface, so the stepping core and the offline loop drive it
unchanged) whose step is MuJoCo's.  The model is built in code, from the parameters the
native engine reads (:func:`arm_mjcf`):

* each link a body on a hinge about z at the previous link's tip, its mass at
  ``com_fraction * l`` along it, ``I`` about z (gravity along -y, as the native model);
  its collision shape a capsule of ``arm.link_radius`` along the link;
* each obstacle segment a static capsule of ``obstacles.radius`` (an infinite line: a
  segment extended 1 km each way); links collide with obstacles, not with each other;
* the joint limits as MuJoCo joint ranges (soft constraints, see below).

Integrator: RK4 at the native step ``h = control_period / substeps``.  It is the only
MuJoCo integrator that reproduces the native RK4 to 1e-6 rad over 5 s (measured on Q2
and Q4 closed loop with friction off: RK4 2e-16 rad, the same arithmetic; Euler and
implicitfast 2.5e-5 and 7.1e-5 rad, first order), and MuJoCo's RK4 handles contacts.

Friction: viscous friction ``F_v`` is MuJoCo's joint ``damping`` (evaluated at every RK4
stage, as the native engine does); the Coulomb and Stribeck part of the native model
(:func:`arm_sim.kernels.friction_torques` without ``F_v``) is computed from the rate at
the start of each step and applied as ``qfrc_applied`` over it, so it is held across
the four stages where the native engine re-evaluates it.  The cost: with the assignment's
friction the engines agree to 3e-6 rad over 5 s of Q2, 2.3e-5 of Q4 and 7.7e-5 of Q5
(the stiction region ``|v| < v_eps`` is where the held term lags), not 1e-16.

Contact softness: ``solref = (0.004, 1)`` (a 4 ms time constant, critically damped: 8
steps of 0.5 ms, MuJoCo's advice is at least 2) and ``solimp = (0.95, 0.99, 0.001)``:
the steady penetration of a 1 kg arm pushed with 20 N is under 1 mm and the normal force
balances the push to 0.1 %.  The default ``0.02`` lets the arm sink about 15 mm into a
wall under the same push.  The joint ranges are stiffer, ``solreflimit = (0.002, 1)``,
``solimplimit = (0.99, 0.999, 0.001)`` (measured: a 3 rad/s impact overshoots by 4e-3
rad; the assignment's largest actuator torques, 150/80/40 N m, held against the limits push
the joints 0.023 to 0.026 rad beyond; 0.004 s: 0.06 rad): a joint is found beyond its
limit by at most :data:`LIMIT_TOLERANCE` rad.  Being soft is what MuJoCo's constraints
are; the native engine's stop is hard (never beyond).

The engine imports ``mujoco`` (a product dependency, requirements.txt) when it is built,
so the native engine never loads it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from arm_sim import kernels
from arm_sim.model import PlanarArm
from arm_sim.physics import NO_CONTACT, ArmPhysics, Contacts, Friction
from arm_sim.urdf import DEFAULT_LINK_RADIUS
from arm_sim.world import OBSTACLE_RADIUS

__all__ = [
    "CONTACT_SOLIMP",
    "CONTACT_SOLREF",
    "LIMIT_SOLIMP",
    "LIMIT_SOLREF",
    "LIMIT_TOLERANCE",
    "MujocoPhysics",
    "arm_mjcf",
]

CONTACT_SOLREF = (0.004, 1.0)  # time constant [s], damping ratio
CONTACT_SOLIMP = (0.95, 0.99, 0.001)  # impedance at 0 and at width, width [m]
LIMIT_SOLREF = (0.002, 1.0)
LIMIT_SOLIMP = (0.99, 0.999, 0.001)
LIMIT_TOLERANCE = 0.03  # [rad]: the most a joint is found beyond its soft limit (see above)
INFINITE_LINE_HALF_LENGTH = 1000.0  # [m]


def _v(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def arm_mjcf(
    arm: PlanarArm,
    h: float,
    segments: np.ndarray | None = None,
    infinite_lines: bool = False,
    viscous: Sequence[float] | None = None,
    joint_limits: tuple[Sequence[float], Sequence[float]] | None = None,
    link_radius: float = DEFAULT_LINK_RADIUS,
    obstacle_radius: float = OBSTACLE_RADIUS,
) -> str:
    """The MJCF of the arm (and its world) as described in the module doc."""
    n = arm.n
    damping = [0.0] * n if viscous is None else list(viscous)
    body = ""
    for i in reversed(range(n)):
        length = float(arm.link_lengths[i])
        pos = f' pos="{float(arm.link_lengths[i - 1]):.17g} 0 0"' if i else ""
        inertia = max(float(arm.link_inertias[i]), 1e-10)
        limit = ""
        if joint_limits is not None:
            limit = f' limited="true" range="{_v([joint_limits[0][i], joint_limits[1][i]])}"'
        body = (
            f'<body name="link{i + 1}"{pos}>'
            f'<joint name="joint{i + 1}" damping="{damping[i]:.17g}"{limit}/>'
            f'<inertial pos="{float(arm.com_fractions[i] * arm.link_lengths[i]):.17g} 0 0" '
            f'mass="{float(arm.link_masses[i]):.17g}" diaginertia="1e-12 {inertia:.17g} {inertia:.17g}"/>'
            f'<geom name="link{i + 1}" type="capsule" fromto="0 0 0 {length:.17g} 0 0" '
            f'size="{link_radius:.17g}" contype="1" conaffinity="0"/>'
            f"{body}</body>"
        )
    world = ""
    for k, (x1, y1, x2, y2) in enumerate(np.zeros((0, 4)) if segments is None else segments):
        if infinite_lines:
            d = np.array([x2 - x1, y2 - y1]) / np.hypot(x2 - x1, y2 - y1)
            (x1, y1), (x2, y2) = (
                np.array([x1, y1]) - INFINITE_LINE_HALF_LENGTH * d,
                np.array([x2, y2]) + INFINITE_LINE_HALF_LENGTH * d,
            )
        world += (
            f'<geom name="obstacle{k}" type="capsule" fromto="{_v([x1, y1, 0.0, x2, y2, 0.0])}" '
            f'size="{obstacle_radius:.17g}" contype="0" conaffinity="1"/>'
        )
    motors = "".join(f'<motor joint="joint{i + 1}"/>' for i in range(n))
    return (
        f'<mujoco model="arm"><compiler angle="radian"/>'
        f'<option timestep="{h:.17g}" integrator="RK4" gravity="0 {-arm.gravity:.17g} 0"/>'
        f'<default><joint type="hinge" axis="0 0 1" armature="0" '
        f'solreflimit="{_v(LIMIT_SOLREF)}" solimplimit="{_v(LIMIT_SOLIMP)}"/>'
        f'<geom solref="{_v(CONTACT_SOLREF)}" solimp="{_v(CONTACT_SOLIMP)}" condim="3"/></default>'
        f"<worldbody>{world}{body}</worldbody><actuator>{motors}</actuator></mujoco>"
    )


class MujocoPhysics(ArmPhysics):
    """:class:`ArmPhysics` stepped by MuJoCo (see the module doc); ``obstacles`` is the
    ``(k, 4)`` segment array.  After each step :attr:`contacts` holds the contacts."""

    engine = "mujoco"
    reports_contacts = True

    def __init__(
        self,
        arm: PlanarArm,
        friction: Friction | None = None,
        torque_limits: Sequence[float] | None = None,
        *,
        dt: float,  # the simulator table's (arm_sim.simulator_params): no second default
        substeps: int,
        joint_limits: tuple[Sequence[float], Sequence[float]] | None = None,
        obstacles: np.ndarray | None = None,
        infinite_lines: bool = False,
        link_radius: float = DEFAULT_LINK_RADIUS,
        obstacle_radius: float = OBSTACLE_RADIUS,
    ) -> None:
        super().__init__(
            arm, friction, torque_limits, dt=dt, substeps=substeps, joint_limits=joint_limits
        )
        import mujoco  # here: the native engine never loads it

        self._mj = mujoco
        self.obstacles = np.zeros((0, 4)) if obstacles is None else np.asarray(obstacles, float)
        self.infinite_lines = bool(infinite_lines)
        self.link_radius = float(link_radius)
        self.obstacle_radius = float(obstacle_radius)
        f = self.friction
        self.xml = arm_mjcf(
            arm,
            self._h,
            self.obstacles,
            infinite_lines,
            f.viscous,
            None if joint_limits is None else (self.lower, self.upper),
            link_radius,
            obstacle_radius,
        )
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        # the Coulomb and Stribeck part of the native friction (F_v is MuJoCo's damping)
        self._dry = f.array()
        self._dry[0] = 0.0
        self._dry_tau = np.zeros(arm.n)
        self._f6 = np.zeros(6)
        # the per-tick path: MuJoCo's arrays looked up once (each attribute access makes a
        # new view), and the scratch a step needs
        d = self.data
        self._qpos, self._qvel, self._applied = d.qpos, d.qvel, d.qfrc_applied
        self._vs, self._ve = f.stribeck_velocity, f.stiction_velocity
        self._q0, self._qd0 = np.zeros(arm.n), np.zeros(arm.n)
        self._obstacle_geoms = frozenset(
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle{k}")
            for k in range(len(self.obstacles))
        )
        self._link_of_body = {
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"link{i + 1}"): i
            for i in range(arm.n)
        }
        self.contacts = NO_CONTACT

    def reset(self, q, qd=None, t: float = 0.0):
        state = super().reset(q, qd, t)
        mj, d = self._mj, self.data
        mj.mj_resetData(self.model, d)
        d.qpos[:] = self._q
        d.qvel[:] = self._qd
        mj.mj_forward(self.model, d)
        self.contacts = self._read_contacts()
        return state

    def advance(self, tau_cmd) -> None:
        self._take_saturated(tau_cmd, self._tau, self._sat)
        mj, m, d = self._mj, self.model, self.data
        qpos, qvel, applied = self._qpos, self._qvel, self._applied
        self._q0[:] = qpos
        self._qd0[:] = qvel
        t0 = d.time
        dry, vs, ve, dry_tau, tau = self._dry, self._vs, self._ve, self._dry_tau, self._tau
        for _ in range(self.substeps):
            kernels.friction_torques(dry, vs, ve, qvel, dry_tau)
            np.subtract(tau, dry_tau, out=applied)
            mj.mj_step(m, d)
        if not (kernels.all_finite(qpos) and kernels.all_finite(qvel)):
            qpos[:], qvel[:], d.time = self._q0, self._qd0, t0
            mj.mj_forward(m, d)
            raise FloatingPointError(
                "integration diverged (non-finite state); reduce dt or add substeps"
            )
        self._q[:] = qpos
        self._qd[:] = qvel
        kernels.friction_torques(self._core[2], vs, ve, self._qd, self._tau_f)
        self.contacts = self._read_contacts() if d.ncon else NO_CONTACT
        self.steps += 1

    def _read_contacts(self) -> Contacts:
        """The arm-obstacle contacts of the current MuJoCo state (see :class:`Contacts`)."""
        mj, m, d = self._mj, self.model, self.data
        points, forces, normal, links = [], [], [], []
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self._obstacle_geoms:
                sign, arm_geom = 1.0, g2  # the normal points from geom1 (the obstacle) to the arm
            elif g2 in self._obstacle_geoms:
                sign, arm_geom = -1.0, g1
            else:
                continue
            mj.mj_contactForce(m, d, i, self._f6)
            frame = np.asarray(c.frame).reshape(3, 3)
            world = self._f6[:3] @ frame  # contact frame -> world: the force on geom2
            points.append(np.asarray(c.pos)[:2])
            forces.append(sign * world[:2])
            normal.append(self._f6[0])
            links.append(self._link_of_body[int(m.geom_bodyid[arm_geom])])
        if not points:
            return NO_CONTACT
        return Contacts(np.array(points), np.array(forces), np.array(normal), np.array(links))

    def warm_up(self) -> None:
        """The shared kernels compiled (friction, kinematics), as the native engine's."""
        X = np.empty(3)
        self.arm.end_effector(self._q, X)
        self.arm.joint_positions(self._q)
        self.arm.gravity_torques(self._q)
        kernels.friction_torques(
            self._dry, self.friction.stribeck_velocity, 1.0, self._qd, self._dry_tau
        )
