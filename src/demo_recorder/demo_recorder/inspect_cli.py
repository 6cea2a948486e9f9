"""``ros2 run demo_recorder inspect``: summarise a bag ."""
import argparse
import sys
from typing import List, Optional


def build_parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(
        prog='ros2 run demo_recorder inspect',
        description='Show storage, duration, topics, types and counts of a rosbag2, '
                    'plus a demonstration summary.')


def main(args: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if args is None else args
    build_parser().parse_args(argv)
    sys.stderr.write('inspect: not implemented yet\n')
    return 1


if __name__ == '__main__':
    sys.exit(main())
