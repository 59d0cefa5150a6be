"""A serial arm of any URDF in three dimensions, through Pinocchio: the robot-model
interface's second implementation (the first, :class:`arm_sim.model.PlanarArm`, stays the
planar arms').

* **The chain.**  The URDF may hold revolute, continuous and prismatic joints about any
  axis, fixed joints and inertias anywhere.  ``joints`` names the controlled joints, base
  to tip (default: those on the way to ``end_effector``, or every movable joint that
  mimics none); the other movable joints (the
  Panda's fingers) are locked at ``locked`` (default: 0, or the nearest limit), and what
  they carry is welded to their parent (Pinocchio's reduced model).  ``end_effector``
  names the controlled frame (default: the child link of the last controlled joint).
* **Refused, with the reason:** a floating or planar joint (a floating base), a link that
  is the child of two joints (a closed loop), more than one root, a controlled joint that
  mimics another, controlled joints that are not one chain in order, a joint or frame
  that is not there.
* **Coordinates.**  The controlled frame's operational coordinates are
  ``x, y, z, rx, ry, rz``: its origin in the world [m], and its orientation as a rotation
  vector ``log(R)`` [rad].  The Jacobian's rows are the origin's velocity and the frame's
  angular velocity, both in world axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``), so its
  rotation rows are not the rotation vector's derivative; an orientation error is taken on
  SO(3) (``log(R_des R^T)``), never as a difference of rotation vectors.  ``Jdot qd`` is the
  frame's classical acceleration at ``qdd = 0``.
* **Gravity** points along -z (the URDF convention).  ``q`` are joint angles and
  displacements (a continuous joint's angle, not Pinocchio's (cos, sin) pair).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from arm_sim.kernels import place_segments
from arm_sim.model import ArmTerms, check_vector
from arm_sim.robot_files import resolve
from arm_sim.robot_model import RobotModel
from arm_sim.urdf_chain import UrdfChainError, chain, child_link, is_ancestor, urdf_joints

__all__ = ["SPATIAL_COORDINATES", "LinkMotion", "SpatialArm", "UrdfChainError", "urdf_joints"]

# the URDF's chain: checked, and walked (arm_sim.urdf_chain)

SPATIAL_COORDINATES = ("x", "y", "z", "rx", "ry", "rz")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class LinkMotion(NamedTuple):
    """The link capsules and the chain's motion at one state (the obstacle rows' input):
    capsule ``k`` is the segment ``a[k] -> b[k]`` (world) of radius ``radius[k]``, fixed in
    the body of controlled joint ``joint[k]`` (0-based); ``S`` ``(6, n)`` the joints'
    motion axes and ``dS`` their time derivative, in Pinocchio's WORLD convention (linear
    part first, taken at the world's origin): the body of joint ``j`` moves with the twist
    ``S[:, :j+1] qd`` and, at ``qdd = 0``, the spatial acceleration ``dS[:, :j+1] qd``."""

    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray
    joint: np.ndarray
    S: np.ndarray
    dS: np.ndarray


class SpatialArm(RobotModel):
    """A fixed-base serial arm from its URDF, in 3D (module doc)."""

    def __init__(
        self,
        urdf: str | Path,
        joints: Sequence[str] | None = None,
        end_effector: str | None = None,
        locked: Mapping[str, float] | None = None,
        gravity: float = 9.81,
    ) -> None:
        path = resolve(urdf)
        text = path.read_text()
        declared = urdf_joints(text)
        self.urdf_path = path
        full = pin.buildModelFromXML(text)
        movable = [n for n in full.names[1:]]
        mimics = {j["name"]: j["mimic"] for j in declared if j["mimic"]}
        if joints:
            controlled = list(joints)
        elif end_effector:  # the movable joints on the way to the frame
            if not full.existFrame(end_effector):
                frames = sorted({f.name for f in full.frames})
                raise UrdfChainError(
                    f"arm.end_effector: no frame {end_effector!r} in {path.name}; frames: {frames}"
                )
            parent = full.frames[full.getFrameId(end_effector)].parentJoint
            controlled = [full.names[j] for j in chain(full, parent)]
        else:
            controlled = [n for n in movable if n not in mimics]
        if not controlled:
            raise UrdfChainError(f"{path.name}: no movable joint to control")
        missing = [n for n in controlled if n not in movable]
        if missing:
            raise UrdfChainError(
                f"arm.joints: {missing} are not movable joints of {path.name}; it has {movable}"
            )
        if len(set(controlled)) != len(controlled):
            raise UrdfChainError(f"arm.joints: duplicate names in {controlled}")
        mimicking = [n for n in controlled if n in mimics]
        if mimicking:
            raise UrdfChainError(
                f"arm.joints: {mimicking} mimic {[mimics[n] for n in mimicking]}: a mimic joint "
                "cannot be controlled on its own (leave it out: it is locked)"
            )
        ids = [full.getJointId(n) for n in controlled]
        for a, b in zip(ids, ids[1:]):
            if not is_ancestor(full, a, b):
                path = [full.names[i] for i in chain(full, ids[-1])]
                raise UrdfChainError(
                    f"arm.joints: {controlled} are not one chain from base to tip, in order "
                    f"({full.names[a]} is not before {full.names[b]} on a path); the chain to "
                    f"{controlled[-1]} is {path}"
                )
        locked_values = {}
        q_full = pin.neutral(full)
        locked = dict(locked or {})
        unknown = [n for n in locked if n not in movable or n in controlled]
        if unknown:
            raise UrdfChainError(
                f"locked: {unknown} are not joints to lock (those are {[n for n in movable if n not in controlled]})"
            )
        lock_ids = []
        for name in movable:
            if name in controlled:
                continue
            jid = full.getJointId(name)
            jm = full.joints[jid]
            lo, hi = full.lowerPositionLimit[jm.idx_q], full.upperPositionLimit[jm.idx_q]
            value = float(locked.get(name, min(max(0.0, lo), hi)))
            if jm.nq == 1:
                q_full[jm.idx_q] = value
            locked_values[name] = value
            lock_ids.append(jid)
        self.locked = locked_values
        model = pin.buildReducedModel(full, lock_ids, q_full) if lock_ids else full
        if gravity is None or not math.isfinite(gravity) or gravity < 0.0:
            raise ValueError(
                f"gravity: must be finite and >= 0 (it points along -z), got {gravity!r}"
            )
        model.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
        self.gravity = float(gravity)
        self.model = model
        self.data = model.createData()
        self.n = model.nv
        self._names = tuple(model.names[1:])
        if list(self._names) != controlled:
            raise UrdfChainError(f"internal: reduced joints {self._names} != {controlled}")
        self._continuous = model.nq != model.nv
        self._neutral = pin.neutral(model)
        frame = end_effector or child_link(declared, controlled[-1])
        if not model.existFrame(frame):
            frames = sorted({f.name for f in model.frames})
            raise UrdfChainError(
                f"arm.end_effector: no frame {frame!r} in {path.name}; frames: {frames}"
            )
        self.end_effector_frame = frame
        self._fid = model.getFrameId(frame)
        self._zeros = np.zeros(self.n)
        self._lower = np.tril_indices(self.n, -1)
        idx_q = [model.joints[i].idx_q for i in range(1, model.njoints)]
        nq1 = [model.joints[i].nq == 1 for i in range(1, model.njoints)]
        lower = np.array(
            [model.lowerPositionLimit[i] if one else -np.inf for i, one in zip(idx_q, nq1)]
        )
        upper = np.array(
            [model.upperPositionLimit[i] if one else np.inf for i, one in zip(idx_q, nq1)]
        )
        self.lower = lower
        self.upper = upper
        self.effort_limits = np.array(model.effortLimit, dtype=float)
        self.velocity_limits = np.array(model.velocityLimit, dtype=float)

    # ------------------------------------------------------------------ names
    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def coordinates(self) -> tuple[str, ...]:
        return SPATIAL_COORDINATES

    def __repr__(self) -> str:
        return f"SpatialArm({self.urdf_path.name!r}, joints={list(self._names)}, end_effector={self.end_effector_frame!r})"

    # ---------------------------------------------------------------- helpers
    def _config(self, q) -> np.ndarray:
        q = check_vector("q", q, self.n)
        if not self._continuous:
            return q
        return pin.integrate(self.model, self._neutral, q)

    def _qd(self, qd) -> np.ndarray:
        return check_vector("qd", qd, self.n)

    def _mass(self, qc) -> np.ndarray:
        M = pin.crba(self.model, self.data, qc).copy()
        M[self._lower] = M.T[self._lower]  # crba fills the upper triangle
        return M

    def _pose(self) -> tuple[np.ndarray, np.ndarray]:
        oMf = self.data.oMf[self._fid]
        return oMf.translation.copy(), oMf.rotation.copy()

    # -------------------------------------------------------------- kinematics
    def frame_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The controlled frame's origin (3,) and rotation matrix (3, 3) in the world."""
        pin.framesForwardKinematics(self.model, self.data, self._config(q))
        return self._pose()

    def forward_kinematics(self, q) -> np.ndarray:
        p, R = self.frame_pose(q)
        return np.concatenate([p, pin.log3(R)])

    def end_effector(self, q, out: np.ndarray) -> np.ndarray:
        out[:] = self.forward_kinematics(q)
        return out

    def joint_positions(self, q) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, self._config(q))
        pts = [self.data.oMi[j].translation for j in range(1, self.model.njoints)]
        return np.array([*pts, self.data.oMf[self._fid].translation])

    def com_positions(self, q) -> np.ndarray:
        """``(n, 3)``: each moving body's centre of mass (what is welded to it included)."""
        pin.forwardKinematics(self.model, self.data, self._config(q))
        return self._coms()

    def _coms(self) -> np.ndarray:
        m, d = self.model, self.data
        return np.array([d.oMi[j].act(m.inertias[j].lever) for j in range(1, m.njoints)])

    def pose(self, X) -> tuple[np.ndarray, np.ndarray]:
        """``[x, y, z, rx, ry, rz]`` as a pose: the origin, and the rotation vector as a
        unit quaternion ``(x, y, z, w)`` (w >= 0)."""
        X = np.asarray(X, dtype=float)
        r = X[3:6]
        angle = float(np.linalg.norm(r))
        # sin(a/2)/a, its series below 1e-8 rad (where 1 - a^2/24 is 1 to double precision)
        k = math.sin(0.5 * angle) / angle if angle > 1e-8 else 0.5
        return X[:3].copy(), np.array([*(k * r), math.cos(0.5 * angle)])

    def jacobian(self, q) -> np.ndarray:
        qc = self._config(q)
        pin.computeJointJacobians(self.model, self.data, qc)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, self._fid, _LWA).copy()

    def jacobian_dot_qdot(self, q, qd) -> np.ndarray:
        qc, qd = self._config(q), self._qd(qd)
        pin.forwardKinematics(self.model, self.data, qc, qd, self._zeros)
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self._fid, _LWA)
        return np.concatenate([a.linear, a.angular])

    def reach_sphere(self) -> tuple[np.ndarray, float]:
        """A sphere the controlled frame never leaves: centred on the first joint's origin,
        its radius the sum of the distances between consecutive joint origins and to the
        frame (at q = 0; they are fixed in the links, whatever q)."""
        p = self.joint_positions(np.zeros(self.n))
        return p[0].copy(), float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())

    # -------------------------------------------------------- collision geometry
    @property
    def link_capsules(
        self,
    ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The moving links' capsules, fitted to their URDF collision geometry
        (:mod:`arm_sim.link_capsules`; the base and what is fixed to it are left out):
        ``(names, joint (m,), a (m, 3), b (m, 3), radius (m,))``, each segment in the frame
        of the controlled joint ``joint`` (0-based) that carries it."""
        if getattr(self, "_capsules", None) is None:
            if list(self.model.parents[1:]) != list(range(self.n)):
                raise UrdfChainError(f"internal: {self!r} is not one chain of joints")
            from arm_sim.link_capsules import collision_points, fit_capsule

            names, joints, a, b, r = [], [], [], [], []
            for link, pts in collision_points(self.urdf_path).items():
                if not self.model.existFrame(link):
                    continue
                frame = self.model.frames[self.model.getFrameId(link)]
                if frame.parentJoint == 0:  # the base: it does not move
                    continue
                R, t = frame.placement.rotation, frame.placement.translation
                cap = fit_capsule(pts @ R.T + t)
                names.append(link)
                joints.append(frame.parentJoint - 1)
                a.append(cap.a)
                b.append(cap.b)
                r.append(cap.radius)
            self._capsules = (
                tuple(names), np.array(joints, dtype=np.int64), np.array(a).reshape(-1, 3),
                np.array(b).reshape(-1, 3), np.array(r, dtype=float),
            )  # fmt: skip
            carriers = sorted({int(j) + 1 for j in joints})  # Pinocchio's joint ids
            self._carriers = (carriers, np.array([carriers.index(int(j) + 1) for j in joints]))
        return self._capsules

    def link_motion(self, q, qd) -> LinkMotion:
        """The capsules in the world and the chain's motion axes at ``(q, qd)``
        (:class:`LinkMotion`)."""
        m, d = self.model, self.data
        qc, qd_ = self._config(q), self._qd(qd)
        _, joint, _, _, radius = self.link_capsules
        pin.computeJointJacobiansTimeVariation(m, d, qc, qd_)  # J, dJ and the placements
        a, b = self._placed_capsules()
        return LinkMotion(a, b, radius, joint, d.J.copy(), d.dJ.copy())

    def capsule_segments(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The capsules' axes in the world at ``q``: ``(a, b)``, each ``(m, 3)``."""
        _ = self.link_capsules  # fitted once
        pin.forwardKinematics(self.model, self.data, self._config(q))
        return self._placed_capsules()

    def _placed_capsules(self) -> tuple[np.ndarray, np.ndarray]:
        """The capsules' axes at the placements the last kinematics left in ``data``."""
        _, _, a_loc, b_loc, _ = self.link_capsules
        carriers, which = self._carriers
        oMi = self.data.oMi
        H = np.array([oMi[j].homogeneous for j in carriers])  # one copy per joint
        a, b = np.empty_like(a_loc), np.empty_like(b_loc)
        place_segments(H, which, a_loc, b_loc, a, b)
        return a, b

    # ---------------------------------------------------------------- dynamics
    def mass_matrix(self, q) -> np.ndarray:
        return self._mass(self._config(q))

    def bias_forces(self, q, qd) -> np.ndarray:
        return pin.nonLinearEffects(self.model, self.data, self._config(q), self._qd(qd)).copy()

    def gravity_torques(self, q) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self.data, self._config(q)).copy()

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        tau = check_vector("tau", tau, self.n)
        return pin.aba(self.model, self.data, self._config(q), self._qd(qd), tau).copy()

    def kinetic_energy(self, q, qd) -> float:
        return float(pin.computeKineticEnergy(self.model, self.data, self._config(q), self._qd(qd)))

    def kinetic_energy_gradient(self, q, qd, out: np.ndarray | None = None) -> np.ndarray:
        """``(n,)`` ``dT/dq = C(q, qd)^T qd``, with Pinocchio's Coriolis matrix (the one
        with ``A-dot - 2 C`` skew, so ``A-dot = C + C^T`` and ``p-dot = tau + C^T qd - g``
        for the momentum ``p = A qd``)."""
        C = pin.computeCoriolisMatrix(self.model, self.data, self._config(q), self._qd(qd))
        g = C.T @ np.asarray(qd, dtype=float)
        if out is None:
            return g
        out[:] = g
        return out

    def potential_energy(self, q) -> float:
        return float(pin.computePotentialEnergy(self.model, self.data, self._config(q)))

    # ------------------------------------------------------------- all at once
    def new_terms(self) -> ArmTerms:
        """The arrays :meth:`terms` fills; ``joint_positions`` and ``com_positions`` stay
        NaN: no task of a spatial arm's tick reads them (its obstacle rows place the link
        capsules themselves), and copying each joint's placement out of Pinocchio costs
        more than the rest of the terms (:meth:`joint_positions` and :meth:`com_positions`
        give them)."""
        n = self.n
        return ArmTerms(
            np.zeros(n), np.zeros(n), np.full((n + 1, 3), np.nan), np.full((n, 3), np.nan),
            np.zeros(6),
            np.zeros(6), np.zeros((6, n)), np.zeros(6), np.zeros((n, n)), np.zeros(n),
            np.zeros(n),
        )  # fmt: skip

    def terms(self, q, qd, out: ArmTerms | None = None) -> ArmTerms:
        t = self.new_terms() if out is None else out
        m, d = self.model, self.data
        qc, qd_ = self._config(q), self._qd(qd)
        t.q[:], t.qd[:] = q, qd_
        pin.forwardKinematics(m, d, qc, qd_, self._zeros)
        pin.computeJointJacobians(m, d, qc)
        pin.updateFramePlacements(m, d)
        p, R = self._pose()
        t.X[:3], t.X[3:] = p, pin.log3(R)
        t.J[:] = pin.getFrameJacobian(m, d, self._fid, _LWA)
        a = pin.getFrameClassicalAcceleration(m, d, self._fid, _LWA)
        t.Jdot_qd[:3], t.Jdot_qd[3:] = a.linear, a.angular
        np.dot(t.J, qd_, out=t.Xd)
        t.A[:] = self._mass(qc)
        t.b[:] = pin.nonLinearEffects(m, d, qc, qd_)
        t.gravity[:] = pin.computeGeneralizedGravity(m, d, qc)
        if out is None:
            for arr in t:
                arr.flags.writeable = False
        return t
