# ROS parameters of wave_node (keyed by node name, any namespace).
/**/wave_node:
  ros__parameters: {}
