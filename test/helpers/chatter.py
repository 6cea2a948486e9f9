"""Talker / listener pair for the cross-process rclpy test.

``python chatter.py talk TOPIC TEXT``: publish TEXT on TOPIC (reliable, transient local) until
killed. ``python chatter.py listen TOPIC TIMEOUT``: print the first message received and exit 0,
or exit 3 after TIMEOUT seconds.
"""
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)


def talk(topic: str, text: str) -> int:
    node = rclpy.create_node('chatter_talker')
    publisher = node.create_publisher(String, topic, QOS)
    node.create_timer(0.05, lambda: publisher.publish(String(data=text)))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
    return 0


def listen(topic: str, timeout: float) -> int:
    node = rclpy.create_node('chatter_listener')
    received = []
    node.create_subscription(String, topic, lambda msg: received.append(msg.data), QOS)
    deadline = time.monotonic() + timeout
    try:
        while not received and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
    if not received:
        return 3
    print(received[0], flush=True)
    return 0


def main() -> int:
    rclpy.init()
    try:
        if sys.argv[1] == 'talk':
            return talk(sys.argv[2], sys.argv[3])
        return listen(sys.argv[2], float(sys.argv[3]))
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
