"""``ros2 run demo_recorder record``: record demonstrations into a rosbag2 ."""
import argparse
import sys
from typing import List, Optional


def build_parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(
        prog='ros2 run demo_recorder record',
        description='Record odom, scan, cmd_vel and goal_pose into a rosbag2 (MCAP or sqlite3).')


def main(args: Optional[List[str]] = None) -> int:
    from rclpy.utilities import remove_ros_args
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    build_parser().parse_args(argv)
    sys.stderr.write('record: not implemented yet\n')
    return 1


if __name__ == '__main__':
    sys.exit(main())
