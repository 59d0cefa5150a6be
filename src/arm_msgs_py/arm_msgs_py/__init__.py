"""The typed Python contract of the arm graph on standard ROS 2 messages.

``names``: topics, joint and coordinate names (pure Python);
``qos``: the QoS profile of each topic;
``convert``: validated conversion between messages and numpy;
``params``: declaring ParamSpecs as ROS parameters with descriptors and a
validating set-parameters callback;
``spin``: running nodes with clean shutdown on SIGINT/SIGTERM.
"""
