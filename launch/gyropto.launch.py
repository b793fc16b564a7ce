"""Full ROS 2 installs: wave, sim and controller nodes with the parameters of config/.

    ros2 launch gyropto_ros gyropto.launch.py [use_sim_time:=true]

(``launch`` is not installable on the PyPI-wheel setup; there ``gyropto demo`` orchestrates the same
three executables.)
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("gyropto_ros"), "config")
    use_sim_time = LaunchConfiguration("use_sim_time")
    common = {"use_sim_time": use_sim_time}
    return LaunchDescription([
        DeclareLaunchArgument("use_sim_time", default_value="true",
                              description="follow the simulator's /clock (lockstep)"),
        Node(package="gyropto_ros", executable="wave_node", name="wave_node", namespace="gyropto",
             parameters=[os.path.join(config, "wave.yaml"), common], output="screen"),
        Node(package="gyropto_ros", executable="sim_node", name="sim_node", namespace="gyropto",
             parameters=[os.path.join(config, "sim.yaml")], output="screen"),
        Node(package="gyropto_ros", executable="controller_node", name="controller_node",
             namespace="gyropto",
             parameters=[os.path.join(config, "controller.yaml"), common], output="screen"),
    ])
