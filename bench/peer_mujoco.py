"""The peer the benchmarks compare against: MuJoCo stepping the same three-link arm.

* :func:`step_rate`: ``mj_step`` calls per second from a Python loop (RK4, the
  q5 arm: links 1 m, 1 kg, COM at mid-link, I = 1/12 kg m^2, gravity -y, joint
  damping and dry friction).
* :func:`osc_real_time_factor`: a 1 kHz closed loop in Python: a cubic x, y
  trajectory sampled with numpy, an operational-space controller written in
  numpy (``tau = J^T Lambda (xdd_ref - Jdot qd) + N^T A qdd_posture + b``, the
  q5 law without the obstacle level) and two RK4 ``mj_step`` per period, as
  ``dt = 1 ms, substeps = 2`` does here.  Returns simulated seconds per wall
  second.

MuJoCo comes from bench/requirements.txt (``make bench`` installs it); the
product never imports it.
"""

from __future__ import annotations

import time

import numpy as np

ARM_XML = """
<mujoco model="planar3">
  <option timestep="{h}" integrator="RK4" gravity="0 -9.81 0">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="{damping}" frictionloss="{friction}"/>
  </default>
  <worldbody>
    <body name="l1">
      <joint name="j1"/>
      <inertial pos="0.5 0 0" mass="1" diaginertia="0.001 0.08333333 0.08333333"/>
      <body name="l2" pos="1 0 0">
        <joint name="j2"/>
        <inertial pos="0.5 0 0" mass="1" diaginertia="0.001 0.08333333 0.08333333"/>
        <body name="l3" pos="1 0 0">
          <joint name="j3"/>
          <inertial pos="0.5 0 0" mass="1" diaginertia="0.001 0.08333333 0.08333333"/>
          <site name="ee" pos="1 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1"/><motor joint="j2"/><motor joint="j3"/>
  </actuator>
</mujoco>
"""

Q0 = np.radians([-40.0, 60.0, 30.0])


def _model(h: float):
    import mujoco

    m = mujoco.MjModel.from_xml_string(ARM_XML.format(h=h, damping=0.1, friction=0.2))
    return mujoco, m, mujoco.MjData(m)


def _best_rate(mujoco, m, d, steps: int) -> float:
    """``mj_step`` calls per second from a Python loop, best of three."""
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def arm_xml(lengths, masses, coms, inertias, h: float, damping=0.1, friction=0.2) -> str:
    """MJCF of an N-link planar arm like ARM_XML (hinges about z, gravity -y, no contact)."""
    body = f'<site name="ee" pos="{lengths[-1]} 0 0"/>'
    for i in reversed(range(len(lengths))):
        pos = f' pos="{lengths[i - 1]} 0 0"' if i else ""
        body = (
            f'<body name="l{i + 1}"{pos}><joint name="j{i + 1}"/>'
            f'<inertial pos="{coms[i] * lengths[i]} 0 0" mass="{masses[i]}" '
            f'diaginertia="0.001 {inertias[i]} {inertias[i]}"/>{body}</body>'
        )
    motors = "".join(f'<motor joint="j{i + 1}"/>' for i in range(len(lengths)))
    return (
        f'<mujoco><option timestep="{h}" integrator="RK4" gravity="0 -9.81 0">'
        '<flag contact="disable"/></option><default><joint type="hinge" axis="0 0 1" '
        f'damping="{damping}" frictionloss="{friction}"/></default><worldbody>{body}'
        f"</worldbody><actuator>{motors}</actuator></mujoco>"
    )


def step_rate_links(lengths, masses, coms, inertias, steps: int = 50_000) -> float:
    """``mj_step`` per second (RK4) of an N-link arm from a Python loop, best of three."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(arm_xml(lengths, masses, coms, inertias, 0.0005))
    d = mujoco.MjData(m)
    d.qpos[:] = 0.1
    d.qvel[:] = 0.3
    return _best_rate(mujoco, m, d, steps)


def step_rate(steps: int = 100_000) -> float:
    """``mj_step`` per second (RK4, 3 links) from a Python loop, best of three."""
    mujoco, m, d = _model(0.0005)
    d.qpos[:] = Q0
    d.qvel[:] = [0.5, -0.2, 0.9]
    return _best_rate(mujoco, m, d, steps)


def osc_real_time_factor(seconds: float = 30.0) -> float:
    """Simulated seconds per wall second of the numpy OSC + MuJoCo loop (see module doc)."""
    mujoco, m, d = _model(0.0005)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "ee")
    d.qpos[:] = Q0
    mujoco.mj_forward(m, d)
    start = d.site_xpos[site, :2].copy()
    goal = np.array([0.8, 2.0])
    tf = 4.0
    A = np.zeros((3, 3))
    jacp = np.zeros((3, 3))
    jdot = np.zeros((3, 3))
    kp, kd, kpq, kdq = 100.0, 20.0, 25.0, 10.0
    steps = int(round(seconds * 1000))
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * 1e-3
        s = min(max(t / tf, 0.0), 1.0)  # cubic from rest to rest
        blend, dblend, ddblend = 3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / tf, (6 - 12 * s) / tf**2
        if t >= tf:
            dblend = ddblend = 0.0
        x_des = start + blend * (goal - start)
        xd_des = dblend * (goal - start)
        xdd_des = ddblend * (goal - start)
        mujoco.mj_fullM(m, d, A)
        mujoco.mj_jacSite(m, d, jacp, None, site)
        mujoco.mj_jacDot(m, d, jdot, None, d.site_xpos[site], m.site_bodyid[site])
        J = jacp[:2]
        qd = d.qvel
        A_inv = np.linalg.inv(A)
        Lam = np.linalg.inv(J @ A_inv @ J.T)
        x = d.site_xpos[site, :2]
        xdd_ref = xdd_des + kp * (x_des - x) + kd * (xd_des - J @ qd)
        F = Lam @ (xdd_ref - jdot[:2] @ qd)
        Jbar = A_inv @ J.T @ Lam
        N = np.eye(3) - Jbar @ J
        qdd_post = kpq * (0.0 - d.qpos) - kdq * qd
        tau = J.T @ F + N.T @ (A @ qdd_post) + d.qfrc_bias
        d.ctrl[:] = tau
        mujoco.mj_step(m, d)
        mujoco.mj_step(m, d)
    wall = time.perf_counter() - t0
    err = float(np.linalg.norm(d.site_xpos[site, :2] - goal))
    if err > 0.05:  # the peer must do the same job, or the comparison means nothing
        raise RuntimeError(f"MuJoCo peer did not reach the goal (error {err:.3f} m)")
    return seconds / wall
