# The Franka Panda on a table, its hand reaching past a post and over a box, with the
# assignment's task hierarchy in 3D:
#   1. joint_limits: a barrier per joint and side, 0.05 rad inside the URDF's limits;
#   2. obstacle: a barrier on the clearance of every link capsule (fitted to the URDF's
#      collision meshes) to every obstacle: the post, the box and the table top;
#   3. operational: the hand's pose (x y z and its orientation, held) along a path that
#      passes too close over the box (the barrier lifts the hand) and beside the post;
#   4. posture: the joints towards the start in the freedom left (seven joints, six rows).
#   bringup config/scenarios/panda_obstacles.yaml
#   python -m arm_control.offline config/scenarios/panda_obstacles.yaml --json
/**:
  ros__parameters:
    use_sim_time: true
    arm:
      urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
      end_effector: panda_hand_tcp
      gravity: 9.81
    obstacles:
      safety_distance: 0.04               # beta [m], surface to surface
      capsules: [0.60, 0.30, 0.0, 0.60, 0.30, 0.55, 0.03]   # the post: x1 y1 z1 x2 y2 z2 r
      boxes: [0.50, 0.20, 0.09, 0.20, 0.12, 0.18]           # the box: centre, full sizes
      floor: true                         # the table top, under the arm's base
      floor_z: 0.0

bringup:
  ros__parameters:
    duration: 5.0

simulator:
  ros__parameters:
    engine: native
    friction:
      viscous: [0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05]
      coulomb: []
    torque_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]   # the URDF's effort limits
    initial_positions: [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]
    control_period: 0.001
    substeps: 2

trajectory:
  ros__parameters:
    coordinates: [x, "y", z, rx, ry, rz]
    kind: quintic
    times: [0.0, 1.0, 2.5, 4.0]
    # from the measured pose (replaced at the start), down, over the box (2 cm closer than
    # the barrier lets the fingers come), and down beside the post; the hand's orientation
    # held (a rotation vector)
    waypoints: [0.484047, 0.0, 0.41263, -3.136854, 0.022902, -0.156974,
                0.48, -0.02, 0.28, -3.136854, 0.022902, -0.156974,
                0.48, 0.20, 0.25, -3.136854, 0.022902, -0.156974,
                0.45, 0.42, 0.16, -3.136854, 0.022902, -0.156974]
    start_from_measured: true

controller:
  ros__parameters:
    task_stack: [joint_limits, obstacle, operational, posture]
    torque_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    tasks:
      joint_limits: {kp: 100.0, kd: 20.0, margin: 0.05}
      obstacle: {kp: 200.0, kd: 30.0, margin: 0.01}
      operational: {kp: 400.0, kd: 40.0, coordinates: [x, "y", z, rx, ry, rz]}
      posture: {kp: 25.0, kd: 10.0, target: [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]}

recorder:
  ros__parameters:
    topics: []
