"""The typed Python contract of the arm graph on standard ROS 2 messages.

Pure (no ROS import), usable by the core, the bag reader and tests:

``names``        topics, frames, joint/coordinate names, task-error labels;
``reference``    the one reference type (coordinates, position, velocity, acceleration);
``parse``        validated reading of every message the project reads back;
``diagnostics``  /diagnostics status names and keys, and reading a status back;
``qos``          the QoS of each topic, as plain data;
``paramspec``    parameter specs and validation (the one parameter mechanism).

ROS adapters (import rclpy or message classes):

``convert``      building the messages;
``ros_qos``      rclpy QoS profiles;
``ros_params``   declaring ParamSpecs as ROS parameters with a validating callback;
``spin``         running nodes with clean shutdown on SIGINT/SIGTERM.
"""
