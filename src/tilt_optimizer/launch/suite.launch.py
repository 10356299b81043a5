"""launch_ros launch file for ROS 2 installations: the three nodes of the suite.

    ros2 launch tilt_optimizer suite.launch.py [network_file:=PATH] [model_namespaces:='[""]']

Then run a case with the launcher's client side, e.g.
    ros2 service call /run_case tilt_interfaces/srv/RunCase "{case_name: xv15-early, seed: 1}"
(`tiltrotor launch CASE` does the same from one command without launch_ros).
DDS is kept on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless the
environment already chose a range.
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    network_file = LaunchConfiguration("network_file")
    return LaunchDescription([
        DeclareLaunchArgument("network_file", default_value="", description="RBF network file for the surrogate"),
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE",
                               os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")),
        Node(package="tilt_model", executable="model_node", name="model_node", output="screen"),
        Node(package="tilt_optimizer", executable="optimizer_node", name="optimizer_node", output="screen"),
        Node(package="tilt_surrogate", executable="surrogate_node", name="surrogate_node", output="screen",
             parameters=[{"network_file": network_file}]),
    ])
