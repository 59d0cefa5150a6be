# The showcase: a redundant seven-link arm (3 m of reach, as the assignment's three links)
# threads a passage in a ceiling and folds past a post, with four priority levels:
#   1. joint_limits: a barrier per joint and side, margin 0.05 rad inside each limit;
#   2. obstacle: the barrier on the end effector and on every link against every
#      segment (the ceiling's two halves and the post);
#   3. operational: the end-effector x, y along a quintic through the gap;
#   4. posture: the joints towards zero in what freedom is left (seven joints, two
#      coordinates: five degrees of freedom for the levels above to use).
# The straight path from the start to the goal goes through the ceiling; the post
# stands where the middle links would swing when the arm folds (the end effector never
# comes near it: without the whole-arm rows, tasks.obstacle.whole_arm false, a middle
# link goes through it).
/**:
  ros__parameters:
    use_sim_time: true
    arm:
      link_lengths: [0.45, 0.45, 0.45, 0.45, 0.4, 0.4, 0.4]
      link_masses: [1.2, 1.0, 0.9, 0.8, 0.6, 0.5, 0.4]
      com_fractions: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
      link_inertias: [0.02025, 0.016875, 0.0151875, 0.0135, 0.008, 0.0066667, 0.0053333]  # rods: m l^2 / 12
      gravity: 9.81
      joint_lower_limits: [-2.6, -2.6, -2.6, -2.6, -2.6, -2.6, -2.6]
      joint_upper_limits: [2.6, 2.6, 2.6, 2.6, 2.6, 2.6, 2.6]
    friction:
      viscous: [0.1, 0.08, 0.06, 0.05, 0.04, 0.03, 0.02]
      coulomb: [0.1, 0.08, 0.06, 0.05, 0.04, 0.03, 0.02]
      static: []
    torque_limits: [120.0, 90.0, 60.0, 40.0, 25.0, 15.0, 8.0]
    initial_positions: [0.6, -0.2, -0.2, -0.2, -0.2, -0.2, -0.2]
    obstacles:
      segments: [-1.5, 1.9, 0.5, 1.9,     # the ceiling, left of the gap [m]
                 1.1, 1.9, 3.2, 1.9,      # the ceiling, right of it: a 0.6 m passage
                 0.05, 0.7, 0.05, 1.45]   # a post the middle links would hit
      safety_distance: 0.06               # beta [m]

bringup:
  ros__parameters:
    duration: 8.0

simulator:
  ros__parameters:
    control_period: 0.001
    substeps: 2

trajectory:
  ros__parameters:
    coordinates: [x, "y"]
    kind: quintic
    times: [0.0, 2.5, 5.0, 6.5]
    waypoints: [0.0, 0.0,     # replaced by the measured start (2.77, 0.06)
                0.8, 1.45,    # under the gap
                0.8, 2.35,    # through it
                0.3, 2.6]     # the goal, above the ceiling
    start_from_measured: true

controller:
  ros__parameters:
    task_stack: [joint_limits, obstacle, operational, posture]
    tasks:
      joint_limits: {kp: 100.0, kd: 20.0, margin: 0.05}
      obstacle: {kp: 200.0, kd: 30.0, margin: 0.02}
      operational: {kp: 100.0, kd: 20.0, coordinates: [x, "y"]}
      posture: {kp: 4.0, kd: 4.0, target: []}

recorder:
  ros__parameters:
    topics: []
