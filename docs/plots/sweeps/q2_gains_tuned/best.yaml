# the best run of q2_gains.yaml (joint_rms_deg): bringup q2_joint_space.yaml --params this file
controller:
  ros__parameters:
    tasks:
      joint:
        kp: 1577.6457370999847
        kd: 12.412340027061257
