"""Launch the gear_modal_monitor node (``ros2 launch gear_modal_ros gear_modal_monitor.launch.py``).

Arguments: ``params_file`` (default: the installed ``config/monitor.yaml``), ``namespace``
(default: none; one per turbine, e.g. ``namespace:=t1``), ``autostart`` (true: configure and
activate at start; false: a managed node for a lifecycle manager) and ``log_level``.

The shipped parameter files are keyed ``/**:``, so they apply in any namespace; a file of your
own must have a section for the node's full name (``/**``, ``/t1/gear_modal_monitor``, ...),
else the node says so and exits (code 2) instead of running on defaults.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode


def generate_launch_description():
    share = get_package_share_directory('gear_modal_ros')
    args = [
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'monitor.yaml'),
                              description='ros__parameters file of gear_modal_monitor'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node and its ~/ topics'),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='configure and activate at start-up'),
        DeclareLaunchArgument('log_level', default_value='info'),
    ]
    node = LifecycleNode(
        package='gear_modal_ros', executable='gear_modal_monitor', name='gear_modal_monitor',
        namespace=LaunchConfiguration('namespace'), output='screen',
        parameters=[LaunchConfiguration('params_file'),
                    {'autostart': LaunchConfiguration('autostart')}],
        arguments=['--ros-args', '--log-level', LaunchConfiguration('log_level')])
    return LaunchDescription(args + [node])
