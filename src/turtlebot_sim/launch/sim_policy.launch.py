"""The PyBullet TurtleBot3 sim node plus the policy node: a bringup with no Gazebo.

    ros2 launch turtlebot_sim sim_policy.launch.py [task:=waypoint|obstacle]
        [world:=empty|obstacle|cluttered] [waypoints:='[0.0, 1.0, 1.0, 1.0]']
        [checkpoint:=PATH] [namespace:=/robot1] [use_sim_time:=true] [cmd_vel_stamped:=true]

Starts ``turtlebot_sim sim`` (realtime mode, node ``turtlebot_sim``), ``logo_agent policy``
(node ``policy``) and, where the package is installed, ``robot_state_publisher`` with the
sim's Burger URDF (otherwise one log line says it is skipped; nothing else needs it). Every
topic is relative, so ``namespace`` gives one robot per namespace. Waypoints are odom-frame
``[x1, y1, x2, y2, ...]`` in metres; ``[1, 0]`` and ``[1.0, 0.0]`` are the same (the policy
node reads the list from its text). The obstacle task needs ``world:=obstacle`` (or another
world with obstacles). ``cmd_vel_stamped`` is passed to both nodes, so they always agree on
the message type.
"""
import os

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

URDF = os.path.join(get_package_share_directory('turtlebot_sim'), 'urdf', 'burger.urdf')


def _arg(name: str, value_type) -> ParameterValue:
    """Return launch argument ``name`` as a parameter value of ``value_type`` (checked)."""
    return ParameterValue(LaunchConfiguration(name), value_type=value_type)


def robot_state_publisher(namespace) -> list:
    """Return robot_state_publisher on the sim's URDF, or a log line where it is absent."""
    try:
        get_package_share_directory('robot_state_publisher')
    except PackageNotFoundError:
        return [LogInfo(msg='robot_state_publisher is not installed: no TF for the robot '
                            'links (the sim and the policy do not need it)')]
    with open(URDF, 'r', encoding='utf-8') as f:
        description = f.read()
    return [Node(
        package='robot_state_publisher', executable='robot_state_publisher',
        name='robot_state_publisher', namespace=namespace, output='screen',
        parameters=[{'robot_description': ParameterValue(description, value_type=str),
                     'use_sim_time': _arg('use_sim_time', bool)}])]


def generate_launch_description() -> LaunchDescription:
    namespace = LaunchConfiguration('namespace')
    arguments = [
        DeclareLaunchArgument('task', default_value='waypoint',
                              description='waypoint | obstacle | path/to/task.yaml'),
        DeclareLaunchArgument('world', default_value='empty',
                              description='empty | obstacle | cluttered | path/to/world.yaml'),
        DeclareLaunchArgument('waypoints', default_value='[0.0, 1.0, 1.0, 1.0]',
                              description='[x1, y1, x2, y2, ...] in metres, odom frame'),
        DeclareLaunchArgument('checkpoint', default_value='',
                              description="policy file ('' = the shipped one for the task)"),
        DeclareLaunchArgument('namespace', default_value='',
                              description="robot namespace, e.g. /robot1 ('' = none)"),
        DeclareLaunchArgument('use_sim_time', default_value='true',
                              description='every node follows /clock (the sim publishes it)'),
        DeclareLaunchArgument('cmd_vel_stamped', default_value='true',
                              description='cmd_vel is TwistStamped (true) or Twist (false)'),
    ]
    sim = Node(
        package='turtlebot_sim', executable='sim', name='turtlebot_sim',
        namespace=namespace, output='screen',
        parameters=[{'mode': 'realtime',
                     'world': _arg('world', str),
                     'cmd_vel_stamped': _arg('cmd_vel_stamped', bool),
                     # as in Gazebo launches; the sim paces itself on the steady clock
                     'use_sim_time': _arg('use_sim_time', bool)}])
    policy = Node(
        package='logo_agent', executable='policy', name='policy',
        namespace=namespace, output='screen',
        parameters=[{'task': _arg('task', str),
                     'checkpoint': _arg('checkpoint', str),
                     'waypoints': _arg('waypoints', str),  # the node parses the list
                     'cmd_vel_stamped': _arg('cmd_vel_stamped', bool),
                     'use_sim_time': _arg('use_sim_time', bool)}])
    return LaunchDescription(
        arguments + [sim, policy] + robot_state_publisher(namespace))
