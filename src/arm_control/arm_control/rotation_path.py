r"""An orientation through waypoints, on SO(3): what a :class:`~arm_control.trajectories.Trajectory`
does with a spatial frame's ``rx, ry, rz`` (numpy only).

The waypoints are rotation vectors ``r_i`` (``R_i = exp(r_i)``).  Segment ``i`` turns
about one fixed world axis, the geodesic from ``R_i`` to ``R_i+1``:

    R(t) = exp(s(t) w_i) R_i,    w_i = log(R_i+1 R_i^T),
    omega(t) = s'(t) w_i,        alpha(t) = s''(t) w_i,

with ``s`` the trajectory's own law (cubic or quintic) from 0 to 1, at rest at both
waypoints.  Every sample is a rotation, however far apart the waypoints are; its velocity
and acceleration are the angular velocity and acceleration in world axes, which is what
the frame task's rotation rows compare with (its Jacobian's rows are the frame's angular
velocity), and ``log(R_des R^T)`` is its error.  Interpolating the three numbers of the
rotation vectors one by one would neither keep to the geodesic nor give an angular
velocity (the rotation vector's derivative is not one, unless the axis stays fixed).
"""

from __future__ import annotations

import numpy as np

from arm_control import so3

__all__ = ["ROTATION", "RotationPath"]

ROTATION = ("rx", "ry", "rz")  # a spatial frame's orientation, as a rotation vector


class RotationPath:
    """Rotation vectors ``waypoints`` (k+1, 3) at ``times`` (k+1,), segment by segment on
    the geodesic; ``coefficients(T)``: the (degree+1,) law from 0 at rest to 1 at rest
    over a segment of length T, highest power first."""

    def __init__(self, times: np.ndarray, waypoints: np.ndarray, coefficients) -> None:
        self.times = np.asarray(times, dtype=float)
        self.R = [so3.exp(r) for r in np.asarray(waypoints, dtype=float)]
        self.axes = [so3.log(b @ a.T) for a, b in zip(self.R, self.R[1:])]
        self.laws = [
            np.asarray(coefficients(float(t1 - t0)), dtype=float)
            for t0, t1 in zip(self.times, self.times[1:])
        ]
        self.rates = [np.polyder(c) for c in self.laws]
        self.accels = [np.polyder(c, 2) for c in self.laws]
        self.first, self.last = so3.log(self.R[0]), so3.log(self.R[-1])

    def sample(self, t: float, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray) -> None:
        """The rotation vector, angular velocity and acceleration at ``t`` [s], into the
        (3,) arrays given; the end orientations held at rest outside the times."""
        if t <= self.times[0] or t >= self.times[-1]:
            pos[:] = self.first if t <= self.times[0] else self.last
            vel[:] = 0.0
            acc[:] = 0.0
            return
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        u = t - self.times[i]
        w = self.axes[i]
        s = float(np.polyval(self.laws[i], u))
        pos[:] = so3.log(so3.exp(s * w) @ self.R[i])
        vel[:] = float(np.polyval(self.rates[i], u)) * w
        acc[:] = float(np.polyval(self.accels[i], u)) * w
