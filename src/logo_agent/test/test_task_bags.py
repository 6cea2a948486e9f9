"""Bags become datasets through the task's observation function (demo_recorder's reader)."""
import math

from demo_recorder.bagio import BagWriter, make_qos
from demo_recorder.reader import load_dataset
from geometry_msgs.msg import PoseStamped, Twist
from logo_agent.tasks import load_task
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import LaserScan


def odom(x, y, yaw):
    msg = Odometry()
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(
        yaw / 2)
    return msg


def goal(x, y):
    msg = PoseStamped()
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = 1.0
    return msg


def cmd(v, w):
    msg = Twist()
    msg.linear.x, msg.angular.z = v, w
    return msg


def scan(value):
    msg = LaserScan()
    msg.angle_increment = 2 * math.pi / 360
    msg.range_max = 3.5
    msg.ranges = [value] * 360
    return msg


TYPES = {Odometry: 'nav_msgs/msg/Odometry', PoseStamped: 'geometry_msgs/msg/PoseStamped',
         Twist: 'geometry_msgs/msg/Twist', LaserScan: 'sensor_msgs/msg/LaserScan'}


def write(path, events):
    writer = BagWriter(path)
    for t, topic, msg in events:
        if not writer.has_topic(topic):
            writer.add_topic(topic, TYPES[type(msg)], [make_qos()])
        writer.write(topic, int(t * 1e9), serialize_message(msg))
    writer.close()


def test_obstacle_bag_to_dataset_with_censoring(tmp_path):
    bag = tmp_path / 'demo'
    write(bag, [
        (0.00, '/odom', odom(0.0, 0.0, math.pi / 2)),
        (0.05, '/cmd_vel', cmd(0.22, 0.0)),          # no goal yet: skipped
        (0.06, '/goal_pose', goal(0.0, 1.0)),
        (0.07, '/scan', scan(2.0)),
        (0.10, '/cmd_vel', cmd(0.22, 0.0)),          # row 12
        (0.20, '/odom', odom(0.0, 0.022, math.pi / 2)),
        (0.30, '/cmd_vel', cmd(0.11, 0.7)),          # nearest row (0.11, 0.75): 8
    ])
    task = load_task('obstacle')
    full = load_dataset(bag, task.observation_from_sample, task.config.action_table)
    np.testing.assert_allclose(full.observations, [
        [0.0, -0.5, 0.0, 2, 2, 2, 2, 2, 2],
        [0.0, -0.489, 0.0, 2, 2, 2, 2, 2, 2]], atol=1e-5)
    assert full.actions.tolist() == [12, 8]
    censored = load_dataset(bag, task.observation_from_sample, task.config.action_table,
                            projection=[0, 1, 2])
    assert censored.observations.shape == (2, 3)
    np.testing.assert_allclose(censored.observations, full.observations[:, :3])
