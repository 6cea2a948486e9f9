"""Stand-ins for the sim node and a behaviour-policy node, for the alignment test.

``--role sim``: a unicycle integrated at 30 Hz from the latest cmd_vel, publishing
odom (sensor-data QoS, like Gazebo). ``--role policy``: on every odom, picks a row of
the 15-row action table with :func:`choose` and publishes it on cmd_vel (Twist) and on
cmd_vel_stamped (TwistStamped stamped with the odom's stamp); publishes the goal
(latched). The test records both and checks that the dataset's actions equal
``choose`` applied to each aligned sample: what the real policy/sim pair must satisfy.
"""
import argparse
import math
import sys
import time

from demo_recorder.node_skeleton import run_node
from demo_recorder.reader import yaw_from_quaternion
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
import rclpy
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile

V = (0.0, 0.11, 0.22)
W = (-2.0, -1.0, 0.0, 1.0, 2.0)
GOAL = (0.6, 1.0)


def choose(x: float, y: float, yaw: float, gx: float, gy: float) -> int:
    """Row of the (v, omega) table (v-major, 3 x 5) a simple go-to-goal rule picks."""
    error = math.atan2(gy - y, gx - x) - yaw
    error = math.atan2(math.sin(error), math.cos(error))
    w_index = min(4, max(0, int(round(error / 0.6)) + 2))
    distance = math.hypot(gx - x, gy - y)
    v_index = 0 if distance < 0.05 else (1 if abs(error) > 0.5 else 2)
    return v_index * 5 + w_index


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--role', choices=('sim', 'policy'), required=True)
    parser.add_argument('--seconds', type=float, default=3.0)
    options = parser.parse_args()

    def drive(node) -> None:
        end = time.monotonic() + options.seconds
        if options.role == 'sim':
            state = {'x': 0.0, 'y': 0.0, 'yaw': math.pi / 2, 'v': 0.0, 'w': 0.0}

            def on_cmd(msg):
                state['v'], state['w'] = msg.linear.x, msg.angular.z

            node.create_subscription(Twist, 'cmd_vel', on_cmd, 10)
            odom_pub = node.create_publisher(Odometry, 'odom', qos_profile_sensor_data)
            period = 1.0 / 30.0
            next_tick = time.monotonic()
            while time.monotonic() < end:
                state['x'] += state['v'] * math.cos(state['yaw']) * period
                state['y'] += state['v'] * math.sin(state['yaw']) * period
                state['yaw'] = math.atan2(math.sin(state['yaw'] + state['w'] * period),
                                          math.cos(state['yaw'] + state['w'] * period))
                odom = Odometry()
                odom.header.stamp = node.get_clock().now().to_msg()
                odom.pose.pose.position.x, odom.pose.pose.position.y = state['x'], state['y']
                odom.pose.pose.orientation.z = math.sin(state['yaw'] / 2)
                odom.pose.pose.orientation.w = math.cos(state['yaw'] / 2)
                odom.twist.twist.linear.x, odom.twist.twist.angular.z = state['v'], state['w']
                odom_pub.publish(odom)
                next_tick += period
                while time.monotonic() < next_tick:
                    rclpy.spin_once(node, timeout_sec=max(0.0, next_tick - time.monotonic()))
        else:
            goal = PoseStamped()
            goal.header.frame_id = 'odom'
            goal.pose.position.x, goal.pose.position.y = GOAL
            goal.pose.orientation.w = 1.0
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            node.create_publisher(PoseStamped, 'goal_pose', latched).publish(goal)
            cmd_pub = node.create_publisher(Twist, 'cmd_vel', 10)
            stamped_pub = node.create_publisher(TwistStamped, 'cmd_vel_stamped', 10)

            def on_odom(msg):
                q = msg.pose.pose.orientation
                yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
                row = choose(msg.pose.pose.position.x, msg.pose.pose.position.y, yaw, *GOAL)
                cmd = Twist()
                cmd.linear.x, cmd.angular.z = V[row // 5], W[row % 5]
                cmd_pub.publish(cmd)
                stamped = TwistStamped()
                stamped.header.stamp = msg.header.stamp  # the state this command answers
                stamped.twist = cmd
                stamped_pub.publish(stamped)

            node.create_subscription(Odometry, 'odom', on_odom, qos_profile_sensor_data)
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)

    return run_node('closed_loop', lambda: rclpy.create_node(f'closed_loop_{options.role}'),
                    sys.argv, spin=drive)


if __name__ == '__main__':
    sys.exit(main())
