"""The command line of a node: its own arguments apart from ``--ros-args``, bad input in one line.

rcl parses ``--ros-args`` (remaps, ``-p``, ``--params-file``) itself and raises with the C
source locations appended; a user should read what is wrong and nothing else.
"""
import re
import sys
from typing import List, Sequence

from rclpy.utilities import remove_ros_args


def ros_args_error(error: BaseException) -> str:
    """Return rcl's argument error as one line without its source locations."""
    text = ' '.join(str(error).split())
    text = re.sub(r',? at /\S+:\d+', '', text)
    if 'Sequence should be of same type' in text:
        text += ' (write every number of a list the same way, e.g. [1.0, 2.0], not [1.0, 2])'
    return text


def node_args(prog: str, argv: Sequence[str]) -> List[str]:
    """Return ``argv[1:]`` without ROS arguments; exit 2 with one line if rcl rejects them."""
    try:
        return remove_ros_args(list(argv))[1:]
    except RuntimeError as error:  # rclpy's RCLInvalidROSArgsError, an RCLError
        sys.stderr.write(f'{prog}: {ros_args_error(error)}\n')
        raise SystemExit(2) from None
