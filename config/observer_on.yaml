# Overlay: the controller's generalized-momentum disturbance observer on.
#   ros2 run arm_bringup bringup config/scenarios/q4_task_hierarchy.yaml --params config/observer_on.yaml
controller:
  ros__parameters:
    disturbance_observer:
      enabled: true
      gain: 50.0      # K_O [1/s]: the estimate follows the friction with a 20 ms lag
