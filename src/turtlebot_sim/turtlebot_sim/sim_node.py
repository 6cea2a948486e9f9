"""``ros2 run turtlebot_sim sim``: the simulator as a ROS 2 node (filled by the simulator work)."""
import argparse
import sys
from typing import List, Optional


def build_parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(
        prog='ros2 run turtlebot_sim sim',
        description='PyBullet TurtleBot3 Burger simulator node: publishes odom and scan, '
                    'subscribes cmd_vel, serves reset_simulation. Parameters come from '
                    '--ros-args --params-file config/sim.yaml.')


def main(args: Optional[List[str]] = None) -> int:
    from rclpy.utilities import remove_ros_args
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    build_parser().parse_args(argv)
    sys.stderr.write('sim: not implemented yet\n')
    return 1


if __name__ == '__main__':
    sys.exit(main())
