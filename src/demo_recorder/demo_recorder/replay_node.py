"""``ros2 run demo_recorder replay``: replay a bag onto topics ."""
import argparse
import sys
from typing import List, Optional


def build_parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(
        prog='ros2 run demo_recorder replay',
        description='Publish the messages of a rosbag2 with their original timing.')


def main(args: Optional[List[str]] = None) -> int:
    from rclpy.utilities import remove_ros_args
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    build_parser().parse_args(argv)
    sys.stderr.write('replay: not implemented yet\n')
    return 1


if __name__ == '__main__':
    sys.exit(main())
