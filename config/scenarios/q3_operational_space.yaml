# Q3: operational-space control of X = [theta, x, y] of the end effector.
#   Xdd_ref = Xdd_des + kp (X_des - X) + kd (Xd_des - Xd)
#   qdd_ref = J^+ (Xdd_ref - Jdot qd),  tau = A qdd_ref + b     (Xdd = J qdd + Jdot qd)
# as a one-level stack: tau = J^T Lambda (Xdd_ref - Jdot qd) + b, the same law for a square J.
/**:
  ros__parameters:
    use_sim_time: true
    # the arm, declared once for every node (a node's own section may override it: the
    # controller's model can differ from the simulated truth); N joints = len(link_lengths)
    arm:
      link_lengths: [1.0, 1.0, 1.0]
      link_masses: [1.0, 1.0, 1.0]
      com_fractions: [0.5, 0.5, 0.5]
      link_inertias: [0.08333333333333333, 0.08333333333333333, 0.08333333333333333]
      gravity: 9.81
    # the plant: joint friction (which the controller's model does not know), the
    # actuators' limits [N m] (the controller's too: its lowest levels give way first),
    # and where it starts
    friction:
      viscous: [0.2, 0.1, 0.05]
      coulomb: [0.3, 0.2, 0.1]
      static: [0.6, 0.4, 0.2]
      stribeck_velocity: 0.1
      stiction_velocity: 0.02
    torque_limits: [150.0, 80.0, 40.0]
    initial_positions: [0.5235987755982988, 1.0471975511965976, -0.5235987755982988]  # [30, 60, -30] deg

bringup:
  ros__parameters:
    duration: 4.0

simulator:
  ros__parameters:
    control_period: 0.001
    substeps: 2

trajectory:
  ros__parameters:
    coordinates: [theta, x, "y"]
    kind: cubic
    times: [0.0, 3.0]
    # from the measured pose (theta 60 deg, x 1.366 m, y 2.366 m) to theta 0 deg at (2.0, 1.0) m
    waypoints: [1.0471975511965976, 1.3660254037844388, 2.3660254037844384,
                0.0, 2.0, 1.0]
    start_from_measured: true

controller:
  ros__parameters:
    task_stack: [operational]
    tasks:
      operational: {kp: 400.0, kd: 40.0, coordinates: [theta, x, "y"]}   # wn = 20 rad/s

recorder:
  ros__parameters:
    topics: []
