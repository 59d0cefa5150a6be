# Q4: a two-level hierarchy. Task 1: the end-effector angle to 90 deg; task 2:
# zero joint posture, projected into the dynamically consistent null space of task 1.
#   tau = J_1^T F_1 + J_2|1^T F_2|1 + b,  J_2|1 = J_2 N_1,  N_1 = I - Jbar_1 J_1
# The posture error is shared by the three joints: each ends near 30 deg.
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
    initial_positions: [0.0, 0.0, 0.0]   # stretched along +x

bringup:
  ros__parameters:
    duration: 5.0            # 2 s of cubic, then the posture settles

simulator:
  ros__parameters:
    control_period: 0.001
    substeps: 2

trajectory:
  ros__parameters:
    coordinates: [theta]
    kind: cubic
    times: [0.0, 2.0]
    waypoints: [0.0, 1.5707963267948966]   # -> 90 deg
    start_from_measured: true

controller:
  ros__parameters:
    task_stack: [orientation, posture]
    tasks:
      orientation: {kp: 400.0, kd: 40.0}                         # wn = 20 rad/s, critically damped
      posture: {kp: 25.0, kd: 10.0, target: []}   # wn = 5 rad/s, critically damped

recorder:
  ros__parameters:
    topics: []
