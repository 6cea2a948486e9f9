"""Deterministic demonstration messages, and a publisher process that sends them.

Tests import the generators (via conftest) to know what a bag must contain; run as a
script, this is the separate publisher process of the cross-process tests:

    python known_messages.py --count 30 [--idle 2.0] [--rate 50]

It waits until the recorder subscribed to every topic, publishes ``count`` steps
(odom + cmd_vel + cmd_vel_stamped every step, scan every 6th, goal_pose at steps 0
and count // 2), prints ``done N`` and idles for ``--idle`` seconds.
"""
import argparse
import math
import struct
import sys
import time

SCAN_EVERY = 6
TOPICS = ('odom', 'scan', 'cmd_vel', 'cmd_vel_stamped', 'goal_pose')


def _stamp(msg, step: int) -> None:
    msg.header.stamp.sec = 1000 + step // 10
    msg.header.stamp.nanosec = (step % 10) * 100_000_000


def make_odom(step: int):
    from nav_msgs.msg import Odometry
    msg = Odometry()
    _stamp(msg, step)
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_footprint'
    yaw = 0.05 * step - 1.0
    msg.pose.pose.position.x = 0.01 * step
    msg.pose.pose.position.y = -0.02 * step + 0.5
    msg.pose.pose.orientation.z = math.sin(yaw / 2)
    msg.pose.pose.orientation.w = math.cos(yaw / 2)
    msg.pose.covariance[0] = 0.001 * step
    msg.twist.twist.linear.x = 0.2 * math.sin(0.1 * step)
    msg.twist.twist.angular.z = 1.5 * math.cos(0.1 * step)
    return msg


def _f32(value: float) -> float:
    return struct.unpack('f', struct.pack('f', value))[0]


def make_scan(step: int):
    from sensor_msgs.msg import LaserScan
    msg = LaserScan()
    _stamp(msg, step)
    msg.header.frame_id = 'base_scan'
    # float32 fields hold values float32 represents exactly, so equality is exact
    msg.angle_min = 0.0
    msg.angle_max = _f32(2 * math.pi - math.radians(1))
    msg.angle_increment = _f32(math.radians(1))
    msg.range_min = _f32(0.12)
    msg.range_max = 3.5
    msg.ranges = [float('inf') if (i + step) % 17 == 0 else 0.2 + 0.01 * ((i * 7 + step) % 300)
                  for i in range(360)]
    return msg


def command_of(step: int):
    return 0.22 * ((step % 5) / 4.0), 2.84 * ((step % 3) - 1) / 2.0


def make_twist(step: int):
    from geometry_msgs.msg import Twist
    msg = Twist()
    msg.linear.x, msg.angular.z = command_of(step)
    return msg


def make_twist_stamped(step: int):
    from geometry_msgs.msg import TwistStamped
    msg = TwistStamped()
    _stamp(msg, step)
    msg.header.frame_id = 'base_footprint'
    msg.twist = make_twist(step)
    return msg


def make_goal(step: int):
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    _stamp(msg, step)
    msg.header.frame_id = 'odom'
    msg.pose.position.x = -0.5 + 0.01 * step
    msg.pose.position.y = 1.0
    msg.pose.orientation.w = 1.0
    return msg


def expected_messages(count: int):
    """{topic: [messages]} the publisher sends for ``count`` steps."""
    goals = sorted({0, count // 2})
    return {
        'odom': [make_odom(i) for i in range(count)],
        'scan': [make_scan(i) for i in range(0, count, SCAN_EVERY)],
        'cmd_vel': [make_twist(i) for i in range(count)],
        'cmd_vel_stamped': [make_twist_stamped(i) for i in range(count)],
        'goal_pose': [make_goal(i) for i in goals],
    }


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--count', type=int, default=30)
    parser.add_argument('--rate', type=float, default=50.0)
    parser.add_argument('--idle', type=float, default=1.0)
    parser.add_argument('--wait', type=float, default=20.0)
    options = parser.parse_args()

    import rclpy
    from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import (DurabilityPolicy, qos_profile_sensor_data, QoSProfile,
                           ReliabilityPolicy)
    from sensor_msgs.msg import LaserScan

    from demo_recorder.node_skeleton import run_node

    def drive(node) -> None:
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pubs = {
            'odom': node.create_publisher(Odometry, 'odom', reliable),
            'scan': node.create_publisher(LaserScan, 'scan', qos_profile_sensor_data),
            'cmd_vel': node.create_publisher(Twist, 'cmd_vel', reliable),
            'cmd_vel_stamped': node.create_publisher(TwistStamped, 'cmd_vel_stamped', reliable),
            'goal_pose': node.create_publisher(PoseStamped, 'goal_pose', latched),
        }
        deadline = time.monotonic() + options.wait
        while not all(p.get_subscription_count() for p in pubs.values()):
            if time.monotonic() > deadline:
                sys.stderr.write('known_publisher: no recorder subscribed\n')
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(0.3)  # let the recorder's matching settle on every topic
        expected = expected_messages(options.count)
        goal_steps = {0, options.count // 2}
        goal_iter = iter(expected['goal_pose'])
        period = 1.0 / options.rate
        start = time.monotonic()
        for step in range(options.count):
            if step in goal_steps:
                pubs['goal_pose'].publish(next(goal_iter))
            pubs['odom'].publish(make_odom(step))
            if step % SCAN_EVERY == 0:
                pubs['scan'].publish(make_scan(step))
            time.sleep(0.002)  # the command follows the state it answers
            pubs['cmd_vel'].publish(make_twist(step))
            pubs['cmd_vel_stamped'].publish(make_twist_stamped(step))
            delay = start + (step + 1) * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        print(f'done {options.count}', flush=True)
        end = time.monotonic() + options.idle
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)

    return run_node('known_messages', lambda: rclpy.create_node('known_publisher'), sys.argv,
                    spin=drive)


if __name__ == '__main__':
    sys.exit(main())
