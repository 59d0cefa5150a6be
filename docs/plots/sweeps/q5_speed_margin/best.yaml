# the best run of q5_speed_margin.yaml (operational_rms_m): bringup q5_obstacle_avoidance.yaml --params this file
trajectory:
  ros__parameters:
    times:
    - 0.0
    - 2.0
controller:
  ros__parameters:
    tasks:
      obstacle:
        margin: 0.0
