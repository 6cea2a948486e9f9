"""A stand-in for ``ros2 topic pub --rate R TOPIC geometry_msgs/msg/TwistStamped {header: auto}``.

    python topic_pub_standin.py --rate 10 --node-name cmd_vel_idle TOPIC [--twist]

Publishes an all-zero TwistStamped (header.stamp = now, as ``header: auto`` does) or Twist
at ``rate`` Hz with the ros2cli defaults (reliable, volatile, depth 1). Like ``ros2 topic
pub`` it dies with the default handlers: SIGINT, SIGTERM and SIGHUP end it at once.
"""
import argparse
import sys

from demo_recorder.node_skeleton import node_args, run_node
from geometry_msgs.msg import Twist, TwistStamped
import rclpy
from rclpy.qos import QoSProfile


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('topic')
    parser.add_argument('--rate', type=float, default=10.0)
    parser.add_argument('--node-name', default='ros2cli_pub')
    parser.add_argument('--twist', action='store_true')
    args = parser.parse_args(node_args('topic_pub_standin', sys.argv))
    msg_type = Twist if args.twist else TwistStamped

    def make_node():
        node = rclpy.create_node(args.node_name)
        pub = node.create_publisher(msg_type, args.topic, QoSProfile(depth=1))

        def tick() -> None:
            msg = msg_type()
            if not args.twist:
                msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
        node.create_timer(1.0 / args.rate, tick)
        return node
    # rclpy's own handlers, and SIGHUP's default: each of the three ends it at once.
    return run_node('topic_pub_standin', make_node, sys.argv)


if __name__ == '__main__':
    sys.exit(main())
