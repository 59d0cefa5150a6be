# Q2's joint gains, a 4 x 4 grid: how the tracking error trades against the effort as
# kp and kd rise (kd = 2 sqrt(kp) is critical damping: 20 at kp 100, 40 at 400); the
# best is the least RMS error whose peak torque stays within joint 1's 150 N m.
#   python -m arm_control.sweep config/sweeps/q2_gains.yaml
sweep:
  scenario: ../scenarios/q2_joint_space.yaml
  grid:
    controller.tasks.joint.kp: [25.0, 100.0, 400.0, 1600.0]
    controller.tasks.joint.kd: [10.0, 20.0, 40.0, 80.0]
  metrics: [joint_rms_deg, joint_final_deg, joint_settle_s, effort_rms_Nm, peak_torque_Nm]
  objective: {minimize: joint_rms_deg, constraint: "peak_torque_Nm <= 150"}
  pareto: [joint_rms_deg, effort_rms_Nm]
