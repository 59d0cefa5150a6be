# A Universal Robots UR5 (example-robot-data's URDF), a non-redundant 6-DoF arm from a
# second vendor: the tool flange's pose (x y z and its orientation) along a quintic to a
# goal 0.24 m away, turned 0.5 rad about the world's z axis.  Six joints, six pose rows:
# no null space is left, so the stack is the one operational task.  The joint and
# torque limits are the URDF's (torque_limits [] = its efforts: 150 and 28 N m).
#   bringup config/scenarios/ur5_reach.yaml
/**:
  ros__parameters:
    use_sim_time: true
    arm:
      urdf: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
      end_effector: tool0
      gravity: 9.81

bringup:
  ros__parameters:
    duration: 3.0

simulator:
  ros__parameters:
    engine: native
    friction:
      viscous: [0.2, 0.2, 0.2, 0.05, 0.05, 0.05]
      coulomb: []
    torque_limits: []
    initial_positions: [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]
    control_period: 0.001
    substeps: 2

trajectory:
  ros__parameters:
    coordinates: [x, "y", z, rx, ry, rz]
    kind: quintic
    times: [0.0, 2.0]
    # from the measured pose (replaced at the start) to -0.10, 0.20, 0.10 m from it, the
    # flange turned 0.5 rad about world z (a rotation vector; interpolated on SO(3))
    waypoints: [0.625746, 0.109216, 0.289857, -2.206343, 2.206318, -0.031340,
                0.525746, 0.309216, 0.389857, -2.679966, 1.589712, -0.022148]
    start_from_measured: true

controller:
  ros__parameters:
    task_stack: [operational]
    torque_limits: []
    tasks:
      operational: {kp: 400.0, kd: 40.0, coordinates: [x, "y", z, rx, ry, rz]}

recorder:
  ros__parameters:
    topics: []
