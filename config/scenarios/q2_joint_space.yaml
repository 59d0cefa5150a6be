# Q2: joint-space computed-torque control of the assignment's three-link arm.
#   qdd_ref = qdd_des + kp (q_des - q) + kd (qd_des - qd),  tau = A(q) qdd_ref + b(q, qd)
# The controller's model has no friction: the simulated joint friction (with a
# stiction peak) is what makes the small tracking transient and the "dip in the
# torques at initial motion" that the assignment describes.
/**:
  ros__parameters:
    use_sim_time: true
    # the arm, declared once for every node (a node's own section may override it: the
    # controller's model can differ from the simulated truth); N joints = len(link_lengths)
    arm:                     # three 1 m, 1 kg uniform rods: a desk-sized arm, I = m l^2 / 12
      link_lengths: [1.0, 1.0, 1.0]
      link_masses: [1.0, 1.0, 1.0]
      com_fractions: [0.5, 0.5, 0.5]
      link_inertias: [0.08333333333333333, 0.08333333333333333, 0.08333333333333333]
      gravity: 9.81
    # the plant: joint friction (which the controller's model does not know), the
    # actuators' limits [N m] (the controller's too: its lowest levels give way first),
    # and where it starts
    friction:                # a geared joint: ~1% of the 44 N m gravity load at joint 1
      viscous: [0.2, 0.1, 0.05]      # [N m s/rad]
      coulomb: [0.3, 0.2, 0.1]       # [N m]
      static: [0.6, 0.4, 0.2]        # [N m] break-away, twice Coulomb
      stribeck_velocity: 0.1         # [rad/s]
      stiction_velocity: 0.02        # [rad/s] smooth region, resolved by 0.5 ms RK4 steps
    torque_limits: [150.0, 80.0, 40.0]
    initial_positions: [-1.0471975511965976, 0.5235987755982988, 0.5235987755982988]  # [-60, 30, 30] deg

bringup:
  ros__parameters:
    duration: 4.0            # [s] cubic over 3 s, then 1 s of hold

simulator:
  ros__parameters:
    control_period: 0.001    # [s] 1 kHz, a typical torque loop
    substeps: 2

trajectory:
  ros__parameters:
    coordinates: [joint1, joint2, joint3]
    kind: cubic              # the assignment's cubic; "quintic" for continuous acceleration
    times: [0.0, 3.0]        # [s]
    waypoints: [-1.0471975511965976, 0.5235987755982988, 0.5235987755982988,
                0.5235987755982988, 0.7853981633974483, -0.5235987755982988]  # -> [30, 45, -30] deg
    start_from_measured: true

controller:
  ros__parameters:
    task_stack: [joint]
    tasks:
      joint: {kp: 400.0, kd: 40.0}   # wn = 20 rad/s, critically damped

recorder:
  ros__parameters:
    topics: []               # [] = every arm topic
