<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>arm_bringup</name>
  <version>0.1.0</version>
  <description>Bringup of a scenario as a ROS 2 graph: the plan checked against the nodes' parameter tables, the nodes started as processes, in one process, or composed (the controller in the simulator's loop), timed parameter changes, supervision, the summary.</description>
  <maintainer email="maintainers@arm-robotics.org">arm maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>arm_msgs_py</exec_depend>
  <exec_depend>arm_sim</exec_depend>
  <exec_depend>arm_control</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
