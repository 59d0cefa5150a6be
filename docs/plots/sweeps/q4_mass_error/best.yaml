# the best run of q4_mass_error.yaml (orientation_final_deg): bringup q4_task_hierarchy.yaml --params this file
controller:
  ros__parameters:
    arm:
      link_masses:
      - 1.0175765603053992
      - 1.1608860318863954
      - 0.9908614095356825
