# make bench: the q5 graph with the MuJoCo engine
simulator:
  ros__parameters:
    engine: mujoco
