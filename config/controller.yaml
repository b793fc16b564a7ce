# ROS parameters of controller_node (keyed by node name, any namespace).
/**/controller_node:
  ros__parameters: {}
