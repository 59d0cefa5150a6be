"""What the controller and the simulator need of an arm: one interface (numpy only).

A robot model answers, for a state ``(q, qd)`` of its ``n`` controlled joints:

* kinematics: the operational coordinates of its controlled frame
  (:meth:`RobotModel.forward_kinematics`, named by :attr:`RobotModel.coordinates`), the
  origins of its joints (:meth:`RobotModel.joint_positions`), its Jacobian and
  ``Jdot qd``;
* dynamics: the joint-space inertia ``A(q)``, the bias ``b(q, qd)`` (Coriolis,
  centrifugal and gravity) and its gravity part, the energies;
* its names and geometry: :attr:`RobotModel.joint_names`, and the links as segments
  between consecutive joint origins (:meth:`RobotModel.link_segments`: the collision
  geometry the obstacle rows and the contacts use, with a radius of the scenario's);
* :meth:`RobotModel.terms`: all of a tick's quantities at once (an
  :class:`~arm_sim.model.ArmTerms`), into arrays the caller keeps.

Tasks, the stack, the controller and the physics are written against this
interface; :class:`arm_sim.model.PlanarArm` (the compiled planar model) is its
first implementation.  A model of another kind of arm is a new class behind it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from arm_msgs_py import names

__all__ = ["RobotModel"]


class RobotModel(ABC):
    """The arm as the controller and the simulator see it (module doc)."""

    n: int  # controlled joints
    gravity: float  # [m/s^2]
    urdf_path = None  # the URDF file the model was built from (None: built from numbers)
    effort_limits = None  # (n,) the actuators' limits its URDF states [N m] (None: none)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The controlled joints, in order (``/joint_states`` names)."""
        return names.joint_names(self.n)

    @property
    @abstractmethod
    def coordinates(self) -> tuple[str, ...]:
        """The operational coordinates of the controlled frame, in the Jacobian's rows."""

    @property
    def setpoint_coordinates(self) -> tuple[str, ...]:
        """Every coordinate a setpoint may name: the joints, then the frame's."""
        return (*self.joint_names, *self.coordinates)

    @abstractmethod
    def new_terms(self):
        """Arrays for :meth:`terms` to fill, the caller's to keep."""

    @abstractmethod
    def terms(self, q, qd, out=None):
        """Every quantity of one state, computed once (into ``out`` if given)."""

    @abstractmethod
    def forward_kinematics(self, q) -> np.ndarray:
        """The operational coordinates of the controlled frame."""

    @abstractmethod
    def end_effector(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`forward_kinematics` into ``out`` (no allocation)."""

    @abstractmethod
    def joint_positions(self, q) -> np.ndarray:
        """``(n + 1, dim)``: the base, each joint's origin after the first, the frame."""

    @abstractmethod
    def kinetic_energy_gradient(self, q, qd, out: np.ndarray | None = None) -> np.ndarray:
        """``(n,)`` ``dT/dq``: Lagrange's term the generalized momentum ``p = A qd`` needs,
        ``p-dot = tau + dT/dq - g(q)`` (the external-torque observer's)."""

    @abstractmethod
    def pose(self, X) -> tuple[np.ndarray, np.ndarray]:
        """The frame's pose in the world of its operational coordinates ``X``: its origin
        ``(3,)`` [m] and orientation as a unit quaternion ``(x, y, z, w)`` (as
        geometry_msgs/Pose has them)."""

    @abstractmethod
    def jacobian(self, q) -> np.ndarray:
        """``(len(coordinates), n)``."""

    @abstractmethod
    def jacobian_dot_qdot(self, q, qd) -> np.ndarray:
        """``(len(coordinates),)``: ``Jdot qd``."""

    @abstractmethod
    def mass_matrix(self, q) -> np.ndarray:
        """``(n, n)`` A(q), symmetric positive definite."""

    @abstractmethod
    def bias_forces(self, q, qd) -> np.ndarray:
        """``(n,)`` b(q, qd) = Coriolis/centrifugal + gravity."""

    @abstractmethod
    def gravity_torques(self, q) -> np.ndarray:
        """``(n,)`` the gravity part of b."""

    @abstractmethod
    def kinetic_energy(self, q, qd) -> float: ...

    @abstractmethod
    def potential_energy(self, q) -> float: ...

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """``qdd = A^-1 (tau - b)``."""
        return np.linalg.solve(
            self.mass_matrix(q), np.asarray(tau, float) - self.bias_forces(q, qd)
        )

    def link_segments(self, q) -> np.ndarray:
        """``(n, 2, dim)``: each link as the segment from its joint to the next."""
        p = self.joint_positions(q)
        return np.stack([p[:-1], p[1:]], axis=1)
