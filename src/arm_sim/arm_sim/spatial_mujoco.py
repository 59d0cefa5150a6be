"""The MuJoCo engine of a spatial arm: MuJoCo compiles the arm's own URDF (the simulator's
``engine: mujoco`` for a :class:`~arm_sim.spatial_arm.SpatialArm`).

:class:`SpatialMujocoPhysics` is a :class:`~arm_sim.spatial_physics.SpatialPhysics` (the
same state, saturation and per-tick interface) whose step is MuJoCo's:

* **The model** is MuJoCo's URDF import of the same file (:func:`spatial_mjcf`): the
  joints the model locks become fixed joints at their locked value (MuJoCo welds what
  they carry, as Pinocchio's reduced model does); ``package://`` meshes are resolved as
  ROS resolves them (:mod:`arm_sim.robot_files`) and the visual geometry is dropped.
  The links' collision geometry (meshes, or their primitives) collides with the world,
  not with the other links (``contype 0, conaffinity 1`` against the world's
  ``contype 1, conaffinity 0``).
* **Actuation and friction** as in the planar MuJoCo engine (:mod:`arm_sim.mujoco_engine`):
  the saturated torque through ``qfrc_applied``, the viscous friction as MuJoCo's joint
  damping (every RK4 stage), the Coulomb and Stribeck part from the rate at the start
  of each step, held over it; the URDF's own damping, friction loss and armature are
  replaced by the plant's friction.
* **Integrator:** RK4 at the native step; with no contact and no friction it follows the
  native engine to 1e-6 rad over 2 s (tested).  Joint limits are MuJoCo's soft joint
  ranges (the planar engine's stiffness), only where the plant has limits.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from arm_sim import kernels
from arm_sim.physics import Friction
from arm_sim.robot_files import resolve
from arm_sim.spatial_arm import SpatialArm
from arm_sim.spatial_physics import SpatialPhysics
from arm_sim.world import Obstacles

__all__ = ["SpatialMujocoPhysics", "spatial_mjcf"]

# the joint ranges' softness, as the planar MuJoCo engine's
SOLREF_LIMIT = "0.002 1"
SOLIMP_LIMIT = "0.99 0.999 0.001"


def spatial_mjcf(arm: SpatialArm) -> str:
    """The arm's URDF as MuJoCo takes it (module doc): locked joints fixed, meshes
    resolved, visuals dropped, MuJoCo's compiler options in its ``<mujoco>`` element."""
    text = arm.urdf_path.read_text()
    for name in arm.locked:
        text = re.sub(rf'(<joint\s+name="{re.escape(name)}"\s+type=")(\w+)(")', r"\1fixed\3", text)
    # what MuJoCo does not simulate: the visuals, and the simulator plug-ins (Gazebo's,
    # whose own filename="lib....so" is no robot file) and the transmissions
    for tag in ("visual", "gazebo", "transmission"):
        text = re.sub(rf"<{tag}\b.*?</{tag}>", "", text, flags=re.S)

    def absolute(m: re.Match) -> str:
        return f'{m.group(1)}filename="{resolve(m.group(2))}"'

    text = re.sub(r'(<mesh\b[^>]*?\s)filename="([^"]+)"', absolute, text)
    i = text.index(">", text.index("<robot")) + 1
    compiler = (
        '<mujoco><compiler fusestatic="false" discardvisual="true" strippath="false" '
        'balanceinertia="false"/></mujoco>'
    )
    return text[:i] + compiler + text[i:]


def add_obstacles(spec, world: Obstacles) -> None:
    """The world's 3D obstacles as static geoms of the world body (``contype 1,
    conaffinity 0``: they collide with the links, not with each other): spheres, capsules
    (``fromto``), boxes (half sizes) and the floor as a plane."""
    import mujoco

    G = mujoco.mjtGeom
    body = spec.worldbody
    for i, (x, y, z, r) in enumerate(world.spheres):
        body.add_geom(name=f"sphere{i + 1}", type=G.mjGEOM_SPHERE, size=[r, 0, 0], pos=[x, y, z])
    for i, c in enumerate(world.capsules):
        body.add_geom(
            name=f"capsule{i + 1}", type=G.mjGEOM_CAPSULE, size=[c[6], 0, 0], fromto=c[:6]
        )
    for i, b in enumerate(world.boxes):
        body.add_geom(name=f"box{i + 1}", type=G.mjGEOM_BOX, size=0.5 * b[3:], pos=b[:3])
    if world.floor:
        body.add_geom(name="floor", type=G.mjGEOM_PLANE, size=[0, 0, 1], pos=[0, 0, world.floor_z])
    for g in body.geoms:
        if g.name in world.solid_names():
            g.contype, g.conaffinity = 1, 0


class SpatialMujocoPhysics(SpatialPhysics):
    """:class:`SpatialPhysics` stepped by MuJoCo (module doc)."""

    engine = "mujoco"

    def __init__(
        self,
        arm: SpatialArm,
        friction: Friction | None = None,
        torque_limits: Sequence[float] | None = None,
        *,
        dt: float,  # the simulator table's (arm_sim.simulator_params): no second default
        substeps: int,
        joint_limits: tuple[Sequence[float], Sequence[float]] | None = None,
        obstacles: Obstacles | None = None,
    ) -> None:
        super().__init__(
            arm, friction, torque_limits, dt=dt, substeps=substeps, joint_limits=joint_limits
        )
        import mujoco  # here: the native engine never loads it

        self._mj = mujoco
        self.xml = spatial_mjcf(arm)
        spec = mujoco.MjSpec.from_string(self.xml)
        spec.option.timestep = self._h
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
        for g in spec.geoms:  # the links collide with the world only
            g.contype, g.conaffinity = 0, 1
        if obstacles is not None:
            add_obstacles(spec, obstacles)
        model = spec.compile()
        if model.nv != arm.n:
            raise ValueError(
                f"MuJoCo's model of {arm.urdf_path.name} has {model.nv} dofs, the arm {arm.n}"
            )
        self._dofs = np.array([model.joint(n).dofadr[0] for n in arm.joint_names])
        if not np.array_equal(self._dofs, np.arange(arm.n)):
            raise ValueError(f"MuJoCo orders the joints of {arm.urdf_path.name} differently")
        f = self.friction
        model.dof_damping[:] = f.viscous
        model.dof_frictionloss[:] = 0.0
        model.dof_armature[:] = 0.0
        limited = np.isfinite(self.lower) & np.isfinite(self.upper)
        model.jnt_limited[:] = limited
        model.jnt_range[:] = np.where(limited[:, None], np.stack([self.lower, self.upper], 1), 0.0)
        model.jnt_solref[:] = [float(x) for x in SOLREF_LIMIT.split()]
        model.jnt_solimp[:, :3] = [float(x) for x in SOLIMP_LIMIT.split()]
        self.model = model
        self.data = mujoco.MjData(model)
        self._dry = f.array()
        self._dry[0] = 0.0  # the viscous part is MuJoCo's damping
        self._dry_tau = np.zeros(arm.n)
        d = self.data
        self._qpos, self._qvel, self._applied = d.qpos, d.qvel, d.qfrc_applied
        self._q0, self._qd0 = np.zeros(arm.n), np.zeros(arm.n)

    def reset(self, q, qd=None, t: float = 0.0):
        state = super().reset(q, qd, t)
        mj, d = self._mj, self.data
        mj.mj_resetData(self.model, d)
        d.qpos[:], d.qvel[:] = self._q, self._qd
        mj.mj_forward(self.model, d)
        return state

    def advance(self, tau_cmd) -> None:
        self._take_saturated(tau_cmd, self._tau, self._sat)
        mj, m, d = self._mj, self.model, self.data
        qpos, qvel, applied = self._qpos, self._qvel, self._applied
        self._q0[:], self._qd0[:] = qpos, qvel
        t0 = d.time
        _, _, _, vs, ve = self._core
        for _ in range(self.substeps):
            kernels.friction_torques(self._dry, vs, ve, qvel, self._dry_tau)
            np.subtract(self._tau, self._dry_tau, out=applied)
            mj.mj_step(m, d)
        if not (kernels.all_finite(qpos) and kernels.all_finite(qvel)):
            qpos[:], qvel[:], d.time = self._q0, self._qd0, t0
            mj.mj_forward(m, d)
            raise FloatingPointError(
                "integration diverged (non-finite state); reduce dt or add substeps"
            )
        self._q[:], self._qd[:] = qpos, qvel
        kernels.friction_torques(self._core[2], vs, ve, self._qd, self._tau_f)
        self.steps += 1
