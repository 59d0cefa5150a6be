<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>arm_sim</name>
  <version>0.1.0</version>
  <description>Planar N-link arm model (kinematics, dynamics), physics with joint friction, the simulator and recorder nodes, and bringup of a scenario as a process graph.</description>
  <maintainer email="maintainers@arm-robotics.org">arm maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>arm_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- spatial arms (any serial URDF) and the robots' package:// URIs: ROS packages -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>example-robot-data</exec_depend>
  <!-- PyPI wheels the ROS rosdep database has no key for: defined in rosdep.yaml at the
       repository's root (add it to rosdep's sources first, as README says) -->
  <exec_depend>python3-numba-pip</exec_depend>            <!-- the compiled model -->
  <exec_depend>python3-mcap-pip</exec_depend>             <!-- the bag writer and recovery -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-backports-zstd-pip</exec_depend>   <!-- zstd before Python 3.14 -->
  <exec_depend>python3-mujoco-pip</exec_depend>           <!-- engine: mujoco -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>     <!-- the Foxglove bridge -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
