"""The wave, simulator and controller nodes of one device (and a recorder), on a full ROS 2 install.

    ros2 launch gyropto_ros gyropto.launch.py [mode:=lockstep|real_time] [preset:=jonswap_design] [seed:=-1]
        [dof:=4] [duration:=0] [namespace:=gyropto] [clock_topic:=/clock] [record:=BAG] [log_level:=info]
        [params_file:=FILE]
    ros2 launch gyropto_ros gyropto.launch.py --show-args     # every argument, its default and meaning

The arguments and what they make of each node are gyropto_ros/launch_args.py (tested without launch); a bad
value stops the launch with a message naming it. Each node gets its config/ file, then ``params_file``, then
what the arguments decide (``use_sim_time`` follows ``mode``). On the PyPI-wheel setup, without launch,
``gyropto demo`` orchestrates the same executables.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from gyropto_ros.launch_args import ARGUMENTS, PARAMETER_FILES, plan


def _nodes(context):
    values = {a.name: LaunchConfiguration(a.name).perform(context) for a in ARGUMENTS}
    config = os.path.join(get_package_share_directory("gyropto_ros"), "config")
    actions = []
    for node in plan(values):  # raises LaunchArgumentError, naming the argument, on a bad value
        files = [os.path.join(config, PARAMETER_FILES[node.executable])] if node.executable in PARAMETER_FILES else []
        if values["params_file"]:
            files.append(values["params_file"])
        actions.append(Node(
            package="gyropto_ros", executable=node.executable, name=node.executable,
            namespace=values["namespace"], parameters=[*files, node.parameters],
            remappings=list(node.remaps.items()), ros_arguments=["--log-level", values["log_level"]],
            output="screen"))
    return actions


def generate_launch_description():
    return LaunchDescription([
        *[DeclareLaunchArgument(a.name, default_value=a.default, description=a.description,
                                choices=list(a.choices) or None) for a in ARGUMENTS],
        OpaqueFunction(function=_nodes),
    ])
