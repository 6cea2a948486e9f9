"""Print the policy node's status (``policy/status``, latched JSON) as one line per message.

    python -m logo_agent.nodes.status_echo --ros-args -r __ns:=/NS

Used by deployment runs, which watch for ``"reason": "goal reached"`` without joining the ROS
graph themselves. Stops on SIGINT/SIGTERM.
"""
import signal
import sys
from typing import List, Optional

from demo_recorder.node_skeleton import run_node
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class StatusEcho(Node):
    """Writes every ``policy/status`` message to stdout."""

    def __init__(self) -> None:
        super().__init__('status_echo')
        self.create_subscription(String, 'policy/status', self.on_status, LATCHED)

    def on_status(self, msg: String) -> None:
        sys.stdout.write(msg.data.replace('\n', ' ') + '\n')
        sys.stdout.flush()


def main(args: Optional[List[str]] = None) -> int:
    return run_node('status_echo', StatusEcho, args, stop_signals=(signal.SIGTERM,))


if __name__ == '__main__':
    sys.exit(main())
