# Q4 with the controller's model wrong: each link mass it believes drawn from 0.8 to
# 1.2 times the truth (the simulator keeps the true masses), 16 samples from one seed;
# what it costs the hierarchy's two tasks.
#   python -m arm_control.sweep config/sweeps/q4_mass_error.yaml
sweep:
  scenario: ../scenarios/q4_task_hierarchy.yaml
  random:
    samples: 16
    seed: 4
    ranges:
      controller.arm.link_masses: {factor: [0.8, 1.2]}
  metrics: [orientation_rms_deg, orientation_final_deg, posture_final_deg, posture_settle_s]
  objective: {minimize: orientation_final_deg}
  pareto: [orientation_final_deg, posture_final_deg]
