"""``logo``: the plain command-line interface ."""
import argparse
import sys
from typing import List, Optional


def build_parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(
        prog='logo',
        description='LOGO training, evaluation, experiments and benchmarks without a ROS graph.')


def main(args: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if args is None else args
    build_parser().parse_args(argv)
    sys.stderr.write('logo: not implemented yet\n')
    return 1


if __name__ == '__main__':
    sys.exit(main())
