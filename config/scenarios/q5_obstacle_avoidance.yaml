# Q5: obstacle avoidance. Three levels, highest priority first:
#   1. obstacle: a second-order barrier on the distance of the end effector and
#      of every link to each segment, d'' >= -kd d' - kp (d - beta - margin),
#      enforced only where it binds (an active-set search), at any speed;
#   2. operational: the end-effector x, y on a cubic from the start to the goal,
#      projected into the null space of the active barrier rows, so it keeps
#      tracking along the obstacle while the barrier holds it off;
#   3. posture: zero joint angles in what freedom is left (the third joint
#      would otherwise drift: x, y leave one degree of freedom unregulated).
# The straight path from the start (2.35, 0.47) m to the goal (0.8, 2.0) m
# crosses the wall y = 1.25 m near its left end: the end effector slides along
# the wall, rounds its end and reaches the goal, which is clear of it.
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
    initial_positions: [-0.6981317007977318, 1.0471975511965976, 0.5235987755982988]  # [-40, 60, 30] deg
    # world state, declared once: the simulator draws it, the controller avoids it
    obstacles:
      segments: [1.45, 1.25, 2.8, 1.25]   # x1 y1 x2 y2 [m]: a wall at y = 1.25 m
      safety_distance: 0.1                # beta [m]

bringup:
  ros__parameters:
    duration: 6.0

simulator:
  ros__parameters:
    control_period: 0.001
    substeps: 2

trajectory:
  ros__parameters:
    coordinates: [x, "y"]
    kind: cubic
    times: [0.0, 4.0]
    waypoints: [2.349, 0.465,
                0.8, 2.0]          # [m] the first row is replaced by the measured start
    start_from_measured: true

controller:
  ros__parameters:
    task_stack: [obstacle, operational, posture]
    tasks:
      obstacle: {kp: 200.0, kd: 30.0, margin: 0.02}   # barrier rates 10 and 20 /s
      operational: {kp: 100.0, kd: 20.0, coordinates: [x, "y"]}     # wn = 10 rad/s: gentle when it rounds the wall
      posture: {kp: 10.0, kd: 6.0, target: []}

recorder:
  ros__parameters:
    topics: []
