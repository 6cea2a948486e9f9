"""Talker / listener pair for the cross-process rclpy test.

``python chatter.py talk TOPIC TEXT``: publish TEXT on TOPIC (reliable, transient local) until
killed. ``python chatter.py listen TOPIC TIMEOUT``: print the first message received and exit 0,
or exit 3 after TIMEOUT seconds.
"""
import sys
import time

from demo_recorder.node_skeleton import run_node
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)


def talk(topic: str, text: str) -> int:
    def make_node():
        node = rclpy.create_node('chatter_talker')
        publisher = node.create_publisher(String, topic, QOS)
        node.create_timer(0.05, lambda: publisher.publish(String(data=text)))
        return node
    return run_node('chatter', make_node, sys.argv)


def listen(topic: str, timeout: float) -> int:
    received = []

    def make_node():
        node = rclpy.create_node('chatter_listener')
        node.create_subscription(String, topic, lambda msg: received.append(msg.data), QOS)
        return node

    def wait(node) -> int:
        deadline = time.monotonic() + timeout
        while not received and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not received:
            return 3
        print(received[0], flush=True)
        return 0
    return run_node('chatter', make_node, sys.argv, spin=wait)


def main() -> int:
    if sys.argv[1] == 'talk':
        return talk(sys.argv[2], sys.argv[3])
    return listen(sys.argv[2], float(sys.argv[3]))


if __name__ == '__main__':
    sys.exit(main())
