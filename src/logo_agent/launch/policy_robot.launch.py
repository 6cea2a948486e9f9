"""The policy node on a real TurtleBot3, after ``ros2 launch turtlebot3_bringup robot.launch.py``.

    ros2 launch logo_agent policy_robot.launch.py [task:=waypoint|obstacle] [checkpoint:=PATH]
        [waypoints:='[1.0, 0.0]'] [use_twist_mux:=false|true] [params_file:=PATH]

Starts ``logo_agent policy`` (node ``policy``) with ``params_file`` (default: the installed
config/policy.yaml), then ``task``, ``checkpoint``, ``waypoints`` and ``cmd_vel_stamped`` on
top of it. Waypoints are odom-frame ``[x1, y1, x2, y2, ...]`` in metres (``[1, 0]`` and
``[1.0, 0.0]`` are the same; the node reads the list itself); the odom frame starts at the
robot's pose at bringup, x straight ahead.
``cmd_vel_stamped`` defaults to true: the Jazzy bringup subscribes TwistStamped only.

Command routing:
- ``use_twist_mux:=false`` (default): the policy publishes the robot's ``cmd_vel`` itself.
- ``use_twist_mux:=true``: the policy drives on ``cmd_vel_policy`` (parameters
  ``cmd_vel_topic: cmd_vel_policy``, ``robot_cmd_vel_topic: cmd_vel``; never a remap, which
  would rewrite both) and cmd_vel_mux.launch.py is included: twist_mux forwards teleop
  (``cmd_vel_teleop``), else the policy, else zeros to ``cmd_vel``, so the robot stops within
  0.6 s of the policy falling silent. On Ctrl-C, which reaches all of them at once, the
  policy sends its final zero to ``cmd_vel`` itself.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.conditions import IfCondition, UnlessCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PARAMS = os.path.join(get_package_share_directory('logo_agent'), 'config', 'policy.yaml')
MUX_LAUNCH = os.path.join(get_package_share_directory('logo_agent'), 'launch',
                          'cmd_vel_mux.launch.py')


def _arg(name: str, value_type) -> ParameterValue:
    """Return launch argument ``name`` as a parameter value of ``value_type`` (checked)."""
    return ParameterValue(LaunchConfiguration(name), value_type=value_type)


def policy_node(condition, cmd_vel_topic: str, robot_cmd_vel_topic: str) -> Node:
    """Return the policy node, started when ``condition`` holds.

    ``waypoints`` goes as its text: the node parses the list, so integers work as they do
    with ``ros2 run -p`` (launch_ros would refuse ``[1, 0]`` as a List[float]).
    """
    return Node(
        package='logo_agent', executable='policy', name='policy', output='screen',
        condition=condition,
        parameters=[LaunchConfiguration('params_file'), {
            'task': _arg('task', str),
            'checkpoint': _arg('checkpoint', str),
            'waypoints': _arg('waypoints', str),
            'cmd_vel_stamped': _arg('cmd_vel_stamped', bool),
            'cmd_vel_topic': cmd_vel_topic,
            'robot_cmd_vel_topic': robot_cmd_vel_topic,
        }])


def generate_launch_description() -> LaunchDescription:
    use_mux = LaunchConfiguration('use_twist_mux')
    return LaunchDescription([
        DeclareLaunchArgument('task', default_value='waypoint',
                              description='waypoint | obstacle | path/to/task.yaml'),
        DeclareLaunchArgument('checkpoint', default_value='',
                              description="policy .npz ('' = the shipped one for the task)"),
        DeclareLaunchArgument('waypoints', default_value='[1.0, 0.0]',
                              description='[x1, y1, x2, y2, ...] in metres, odom frame'),
        DeclareLaunchArgument('cmd_vel_stamped', default_value='true',
                              description='cmd_vel is TwistStamped (true: Jazzy bringup)'),
        DeclareLaunchArgument('use_twist_mux', default_value='false',
                              description='route cmd_vel through twist_mux (true | false)'),
        DeclareLaunchArgument('params_file', default_value=PARAMS,
                              description='policy node parameters (node name: policy)'),
        policy_node(UnlessCondition(use_mux), 'cmd_vel', ''),
        policy_node(IfCondition(use_mux), 'cmd_vel_policy', 'cmd_vel'),
        IncludeLaunchDescription(PythonLaunchDescriptionSource(MUX_LAUNCH),
                                 condition=IfCondition(use_mux)),
    ])
