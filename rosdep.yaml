# rosdep keys for the Python packages the arm packages import that the ROS rosdep
# database has no key for: each installs the pinned PyPI wheel (requirements.txt).
# On a full ROS install, before `rosdep install --from-paths src --ignore-src`:
#   echo "yaml file://$PWD/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-arm.list
#   rosdep update
python3-mcap-pip:
  debian: {pip: {packages: [mcap]}}
  ubuntu: {pip: {packages: [mcap]}}
python3-rosbags-pip:
  debian: {pip: {packages: [rosbags]}}
  ubuntu: {pip: {packages: [rosbags]}}
python3-backports-zstd-pip:
  debian: {pip: {packages: [backports.zstd]}}
  ubuntu: {pip: {packages: [backports.zstd]}}
python3-mujoco-pip:
  debian: {pip: {packages: [mujoco]}}
  ubuntu: {pip: {packages: [mujoco]}}
python3-foxglove-sdk-pip:
  debian: {pip: {packages: [foxglove-sdk]}}
  ubuntu: {pip: {packages: [foxglove-sdk]}}
python3-numba-pip:
  debian: {pip: {packages: [numba]}}
  ubuntu: {pip: {packages: [numba]}}
python3-distributed-pip:
  debian: {pip: {packages: [distributed]}}
  ubuntu: {pip: {packages: [distributed]}}
python3-pyarrow-pip:
  debian: {pip: {packages: [pyarrow]}}
  ubuntu: {pip: {packages: [pyarrow]}}
python3-optuna-pip:
  debian: {pip: {packages: [optuna]}}
  ubuntu: {pip: {packages: [optuna]}}
