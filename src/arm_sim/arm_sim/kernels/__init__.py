"""The compiled numeric core of the arm: kinematics, dynamics, friction and RK4.

Each kernel is the one implementation of its formula; :mod:`arm_sim.model`
and :mod:`arm_sim.physics` validate their inputs and call these.  They are
compiled by numba (:func:`arm_sim.jit.njit`, cached on disk by :mod:`arm_sim.jit`, keyed by
the kernel sources, so only the first run of a fresh install or of an edited
kernel pays the compile time) and keep the N-link
loops readable: plain loops over links, no small-array numpy calls.

The arm is passed as ``geom``, a ``(4, N)`` float array with rows link length
``l`` [m], mass ``m`` [kg], centre-of-mass distance ``r = com_fraction * l``
[m] and inertia ``I`` [kg m^2], and the gravity ``g`` [m/s^2] (along -y).
Outputs are written into arrays the caller owns; the scratch arrays a kernel
needs (a few of length N) are allocated inside the call.

Conventions are the model's: ``phi_i = q_1 + .. + q_i``, operational rows
``[theta, x, y]``.  Only numpy and numba are imported.

The kernels live in one module per concern (:mod:`.linalg`, :mod:`.dynamics`,
:mod:`.integrator`, :mod:`.geometry`); this package names them all.
"""

from __future__ import annotations

from arm_sim.jit import njit
from arm_sim.kernels.dynamics import (
    compute_terms,
    dynamics,
    end_effector,
    kinematics,
    kinetic_gradient,
)
from arm_sim.kernels.geometry import closest_point, place_segments, segment_parameter
from arm_sim.kernels.integrator import (
    forward_dynamics,
    friction_torques,
    joint_stop,
    rk4_step,
    saturate,
)
from arm_sim.kernels.linalg import (
    all_finite,
    cholesky_factor,
    cholesky_solve,
    solve_factored,
    spd_inverse,
)

__all__ = [
    "all_finite",
    "closest_point",
    "cholesky_factor",
    "cholesky_solve",
    "compute_terms",
    "dynamics",
    "end_effector",
    "forward_dynamics",
    "friction_torques",
    "kinematics",
    "joint_stop",
    "kinetic_gradient",
    "njit",
    "rk4_step",
    "saturate",
    "place_segments",
    "segment_parameter",
    "solve_factored",
    "spd_inverse",
]
