# Q5: how fast can the path be before the barrier gives way? The cubic's end time
# (the path from the start to the goal) against the barrier's margin, every link's
# clearance and whether the goal is reached.
#   python -m arm_control.sweep config/sweeps/q5_speed_margin.yaml
sweep:
  scenario: ../scenarios/q5_obstacle_avoidance.yaml
  duration: 6.0
  grid:
    trajectory.times: [[0.0, 0.5], [0.0, 0.75], [0.0, 1.0], [0.0, 1.5], [0.0, 2.0], [0.0, 4.0]]
    controller.tasks.obstacle.margin: [0.0, 0.02, 0.05]
  metrics: [clearance_min_m, inside_safety, operational_final_m, operational_rms_m, peak_torque_Nm]
  objective: {minimize: operational_rms_m, constraint: "clearance_min_m >= 0.1"}
  pareto: [operational_rms_m, peak_torque_Nm]
