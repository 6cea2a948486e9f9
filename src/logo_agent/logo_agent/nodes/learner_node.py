"""``ros2 run logo_agent learner``: the learner node ."""
import argparse
import sys
from typing import List, Optional


def build_parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(
        prog='ros2 run logo_agent learner',
        description='Train a LOGO policy from a config, in-process or over ROS topics.')


def main(args: Optional[List[str]] = None) -> int:
    from rclpy.utilities import remove_ros_args
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    build_parser().parse_args(argv)
    sys.stderr.write('learner: not implemented yet\n')
    return 1


if __name__ == '__main__':
    sys.exit(main())
