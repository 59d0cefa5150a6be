# The contact drill, over Q5 (the arm in MuJoCo, with contacts; the stack loses its barrier):
#
#   ros2 run arm_bringup bringup config/scenarios/q5_obstacle_avoidance.yaml \
#       --params config/drills/q5_lose_barrier.yaml --record bags/drill
#
# At t = 1.5 s sim time bringup sets the controller's task_stack to [operational, posture]
# (as `ros2 param set /controller task_stack "[operational, posture]"` would; in lockstep
# the simulator holds the state of the tick of 1.5 s until it is made, so the change lands
# on that tick, and `python -m arm_control.offline ... --params` replays the run exactly):
# nothing keeps the arm off the wall any more.  The
# native engine would let the arm pass through it, as through a drawing; MuJoCo's
# wall stops it, and the arm leans on it for the rest of the run, pushed by the
# operational task towards a goal on the other side.  The bag has the contact force
# (/arm/contact_force; analyze draws contact.png), and Foxglove's 3D panel the contact
# points and force arrows (/arm/markers).
bringup:
  ros__parameters:
    set_parameters: ["1.5 controller task_stack [operational, posture]"]

simulator:
  ros__parameters:
    engine: mujoco
