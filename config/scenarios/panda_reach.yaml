# The Franka Panda (example-robot-data's URDF, with its meshes) in 3D: the hand's pose
# (x y z and its orientation) along a quintic path to a goal 0.31 m away, turned 0.6 rad
# about the world's z axis, with a posture task in the null space of the six hand rows.
# The seven arm joints are controlled; the fingers are locked (arm.joints defaults to the
# joints on the way to arm.end_effector).
#   bringup config/scenarios/panda_reach.yaml            (lockstep, the native engine)
#   python -m arm_control.offline config/scenarios/panda_reach.yaml --json
/**:
  ros__parameters:
    use_sim_time: true
    arm:
      urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
      end_effector: panda_hand_tcp
      gravity: 9.81

bringup:
  ros__parameters:
    duration: 3.0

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
    times: [0.0, 2.0]
    # from the measured pose (replaced at the start) to 0.15, 0.25, -0.10 m from it, the
    # hand turned 0.6 rad about world z (a rotation vector; interpolated on SO(3))
    waypoints: [0.484047, 0.0, 0.41263, -3.136854, 0.022902, -0.156974,
                0.634047, 0.25, 0.31263, -2.975642, -0.896723, -0.148235]
    start_from_measured: true

controller:
  ros__parameters:
    task_stack: [operational, posture]
    torque_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    tasks:
      operational: {kp: 400.0, kd: 40.0, coordinates: [x, "y", z, rx, ry, rz]}
      posture: {kp: 25.0, kd: 10.0, target: [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]}

recorder:
  ros__parameters:
    topics: []
