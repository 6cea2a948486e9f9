"""``ros2 run logo_agent policy``: deploy a trained policy ."""
import argparse
import sys
from typing import List, Optional


def build_parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(
        prog='ros2 run logo_agent policy',
        description='Drive a robot with a trained policy: odom, scan, goal_pose in; cmd_vel out.')


def main(args: Optional[List[str]] = None) -> int:
    from rclpy.utilities import remove_ros_args
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    build_parser().parse_args(argv)
    sys.stderr.write('policy: not implemented yet\n')
    return 1


if __name__ == '__main__':
    sys.exit(main())
