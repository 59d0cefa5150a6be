<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>arm_control</name>
  <version>0.1.0</version>
  <description>Trajectories, tasks and the prioritized task stack for the planar arm; the trajectory and controller nodes; offline closed-loop runs and analysis of recorded bags.</description>
  <maintainer email="maintainers@arm-robotics.org">arm maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>arm_msgs_py</exec_depend>
  <exec_depend>arm_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- PyPI wheels without a ROS rosdep key: defined in rosdep.yaml at the repository's root
       (numba, for the compiled kernels, comes with arm_sim) -->
  <exec_depend>python3-rosbags-pip</exec_depend>          <!-- analyze reads bags -->
  <exec_depend>python3-distributed-pip</exec_depend>      <!-- sweep: Dask's scheduler -->
  <exec_depend>python3-pyarrow-pip</exec_depend>          <!-- sweep: the Parquet table -->
  <exec_depend>python3-optuna-pip</exec_depend>           <!-- sweep: the tuner (optimize) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
