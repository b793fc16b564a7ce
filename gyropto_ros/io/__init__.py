"""ROS-facing glue shared by the nodes: topic names, QoS, message conversions, node plumbing, bags."""
