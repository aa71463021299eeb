"""Robot-PC bring-up of the simulated stack: the three executables with one params file.

    ros2 launch svea_sim svea_sim.launch.py params_file:=<path>

Mirrors what ``svea-bringup`` starts (which is what is tested here: ``launch`` is
not on PyPI, so this file is not exercised on these machines).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    params = LaunchConfiguration("params_file")
    nodes = [("svea_control", "torque_controller"), ("svea_control", "impedance_controller"), ("svea_sim", "plant")]
    return LaunchDescription(
        [DeclareLaunchArgument("params_file", description="ROS params file, e.g. config/ros/sim_main.yaml")]
        + [Node(package=pkg, executable=exe, name=exe, namespace="/svea", parameters=[params], output="screen")
           for pkg, exe in nodes])
