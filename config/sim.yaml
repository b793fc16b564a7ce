# ROS parameters of sim_node (keyed by node name, any namespace).
/**/sim_node:
  ros__parameters: {}
