"""A stand-in Jazzy TurtleBot3 Burger running ROBOTIS's bringup, built from their conventions.

    python fake_tb3.py --lidar lds01|lds02 [--cylinder X Y R] [--twist] [--seed N]
                       [--reset-sleep S] [--ros-args -r __ns:=/ns]

Three nodes in one process, named and wired like the real bringup:

* ``turtlebot3_node`` subscribes ``cmd_vel`` as geometry_msgs/TwistStamped ONLY
  (``enable_stamped_cmd_vel: true``; ``--twist``: Twist only, as with it false), reliable,
  depth 10. Like turtlebot3_node + OpenCR it truncates each command to 0.01 m/s and
  0.01 rad/s, clamps it to the Burger firmware's limits (0.2108 m/s, 2.635 rad/s) and HOLDS
  it forever: there is no command timeout. It serves ``reset`` (std_srvs/Trigger) as
  turtlebot3_node 2.3.6 does (devices/reset.cpp): the gyro calibration sleeps
  ``--reset-sleep`` s (5 upstream) INSIDE the one single-threaded executor, so nothing is
  published or read meanwhile while the robot keeps its command, then odom restarts from
  (0, 0, 0) (odometry.cpp, reset_odometry).
* ``diff_drive_controller`` integrates unicycle kinematics at the held (v, omega) and
  publishes ``odom`` (nav_msgs/Odometry, reliable, depth 10) at 20 Hz, ``odom`` ->
  ``base_footprint``, starting at (0, 0, 0) facing +x.
* ``hlds_laser_publisher`` (LDS-01) or ``ld08_driver`` (LDS-02) publishes ``scan``
  (sensor_msgs/LaserScan, best effort, depth 5: sensor-data QoS) at 5 Hz, frame
  ``base_scan`` 0.032 m behind base_link, ray cast against the cylinder:

  - LDS-01: 360 beams, angle_min 0, increment 2 pi / 360, range 0.12-3.5 m, ranges in mm
    resolution, 0.0 where nothing returns;
  - LDS-02: angle_min about 0.5 deg and increment from a varying rotation speed (speed /
    2300 deg), so 330-345 beams from scan to scan, range_min 0, range_max 100; bins with no
    point (nothing hit, or a point the driver filtered) are NaN.

The collision check is the Burger's footprint circle (radius 0.105 m around base_link)
against the cylinder. SIGUSR1 stops odom (the robot keeps moving on the held command: a
driver that froze); SIGINT/SIGTERM exit. Every 50 ms a JSON line on stdout reports
``{"t", "pose", "cmd", "cmds", "cmd_t", "collided", "clearance", "odom"}`` (``cmd``: the
held command, ``cmd_t``: the monotonic time it arrived; clearance: distance from the
footprint to the cylinder surface, m).
"""
import argparse
import json
import math
import signal
import sys
import threading
import time

from demo_recorder.node_skeleton import node_args, run_node
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from sensor_msgs.msg import LaserScan
from std_srvs.srv import Trigger

MAX_LINEAR = 0.033 * 2 * math.pi * 61 / 60     # OpenCR Burger: wheel radius, 61 rpm
MAX_ANGULAR = MAX_LINEAR / 0.080                # over the turning radius
FOOTPRINT_RADIUS = 0.105
LIDAR_X = -0.032                                # base_scan behind base_link
ODOM_PERIOD = 0.05
SCAN_PERIOD = 0.2


def _firmware(value: float, limit: float) -> float:
    """turtlebot3_node writes int(value * 100); OpenCR multiplies by 0.01 and clamps."""
    return max(-limit, min(limit, int(value * 100) * 0.01))


def ray_cylinder(ox, oy, angles, cx, cy, r):
    """Distances along rays from (ox, oy) at ``angles`` to a cylinder (inf: miss)."""
    dx, dy = np.cos(angles), np.sin(angles)
    fx, fy = ox - cx, oy - cy
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    disc = b * b - c
    out = np.full(angles.shape, np.inf)
    hit = disc >= 0
    t = -b[hit] - np.sqrt(disc[hit])
    out[hit] = np.where(t > 0, t, np.inf)
    return out


class FakeTurtleBot3:
    def __init__(self, args) -> None:
        self.args = args
        self.rng = np.random.default_rng(args.seed)
        self.lock = threading.Lock()
        self.pose = np.zeros(3)
        self.cmd = (0.0, 0.0)
        self.cmds = 0
        self.cmd_t = None   # monotonic time the held command arrived
        self.collided = False
        self.odom_on = True
        self.last_step = time.monotonic()
        reliable10 = QoSProfile(depth=10)
        self.base = rclpy.create_node('turtlebot3_node')
        msg_type = Twist if args.twist else TwistStamped
        self.base.create_subscription(msg_type, 'cmd_vel', self.on_cmd, reliable10)
        self.base.create_service(Trigger, 'reset', self.on_reset)
        self.odom_origin = np.zeros(3)  # the pose odom counts from (moved by a reset)
        self.drive = rclpy.create_node('diff_drive_controller')
        self.odom_pub = self.drive.create_publisher(Odometry, 'odom', reliable10)
        self.drive.create_timer(ODOM_PERIOD, self.on_odom_timer)
        self.lidar = rclpy.create_node(
            'hlds_laser_publisher' if args.lidar == 'lds01' else 'ld08_driver')
        self.scan_pub = self.lidar.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)
        self.lidar.create_timer(SCAN_PERIOD, self.on_scan_timer)
        self.base.create_timer(0.05, self.report)
        self.executor = SingleThreadedExecutor()
        for node in (self.base, self.drive, self.lidar):
            self.executor.add_node(node)

    def spin(self) -> None:
        self.executor.spin()

    def destroy_node(self) -> None:
        """Shut the executor down and destroy the three nodes (run_node's last step)."""
        self.executor.shutdown()
        for node in (self.base, self.drive, self.lidar):
            node.destroy_node()

    # -- turtlebot3_node ----------------------------------------------------------------
    def on_cmd(self, msg) -> None:
        twist = msg if self.args.twist else msg.twist
        with self.lock:
            self.step()
            self.cmd = (_firmware(twist.linear.x, MAX_LINEAR),
                        _firmware(twist.angular.z, MAX_ANGULAR))
            self.cmds += 1
            self.cmd_t = time.monotonic()

    def on_reset(self, request, response):
        time.sleep(self.args.reset_sleep)  # blocks the executor, as rclcpp::sleep_for does
        with self.lock:
            self.step()
            self.odom_origin = self.pose.copy()
        response.success = True
        response.message = 'Calibration End, Odom reset requested'
        return response

    # -- kinematics ---------------------------------------------------------------------
    def step(self) -> None:
        """Advance the pose to now under the held command (exact unicycle arcs)."""
        now = time.monotonic()
        dt, self.last_step = now - self.last_step, now
        v, w = self.cmd
        x, y, yaw = self.pose
        if abs(w) < 1e-9:
            x += v * math.cos(yaw) * dt
            y += v * math.sin(yaw) * dt
        else:
            x += v / w * (math.sin(yaw + w * dt) - math.sin(yaw))
            y -= v / w * (math.cos(yaw + w * dt) - math.cos(yaw))
        yaw = math.atan2(math.sin(yaw + w * dt), math.cos(yaw + w * dt))
        self.pose = np.array([x, y, yaw])
        if self.args.cylinder:
            cx, cy, r = self.args.cylinder
            if math.hypot(x - cx, y - cy) < FOOTPRINT_RADIUS + r:
                self.collided = True

    def clearance(self) -> float:
        if not self.args.cylinder:
            return math.inf
        cx, cy, r = self.args.cylinder
        return math.hypot(self.pose[0] - cx, self.pose[1] - cy) - r - FOOTPRINT_RADIUS

    # -- diff_drive_controller ----------------------------------------------------------
    def on_odom_timer(self) -> None:
        with self.lock:
            self.step()
            if not self.odom_on:
                return
            x0, y0, yaw0 = self.odom_origin
            dx, dy = self.pose[0] - x0, self.pose[1] - y0
            x = math.cos(yaw0) * dx + math.sin(yaw0) * dy
            y = -math.sin(yaw0) * dx + math.cos(yaw0) * dy
            yaw = math.atan2(math.sin(self.pose[2] - yaw0), math.cos(self.pose[2] - yaw0))
            v, w = self.cmd
        msg = Odometry()
        msg.header.stamp = self.drive.get_clock().now().to_msg()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_footprint'
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        msg.pose.pose.orientation.z = math.sin(yaw / 2)
        msg.pose.pose.orientation.w = math.cos(yaw / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(w)
        self.odom_pub.publish(msg)

    # -- lidar driver -------------------------------------------------------------------
    def on_scan_timer(self) -> None:
        with self.lock:
            self.step()
            x, y, yaw = self.pose
        ox, oy = x + LIDAR_X * math.cos(yaw), y + LIDAR_X * math.sin(yaw)
        msg = LaserScan()
        msg.header.stamp = self.lidar.get_clock().now().to_msg()
        msg.header.frame_id = 'base_scan'
        if self.args.lidar == 'lds01':
            beams = 360
            angle_min, increment = 0.0, 2 * math.pi / 360
            msg.range_min, msg.range_max = 0.12, 3.5
        else:
            angle_min = math.radians(self.rng.uniform(0.3, 0.7))
            angle_max = math.radians(self.rng.uniform(359.3, 359.7))
            increment = (angle_max - angle_min) / self.rng.uniform(330, 345)
            beams = int(math.ceil((angle_max - angle_min) / increment))
            msg.range_min, msg.range_max = 0.0, 100.0
        angles = angle_min + np.arange(beams) * increment
        distances = np.full(beams, np.inf)
        if self.args.cylinder:
            cx, cy, r = self.args.cylinder
            distances = ray_cylinder(ox, oy, angles + yaw, cx, cy, r)
        noisy = distances + self.rng.normal(0.0, 0.01, beams)
        if self.args.lidar == 'lds01':
            ranges = np.where(np.isfinite(distances) & (noisy <= 3.5), np.round(noisy, 3), 0.0)
        else:
            ranges = np.where(np.isfinite(distances) & (noisy <= 8.0), np.round(noisy, 3),
                              np.nan)
            ranges[self.rng.random(beams) < 0.03] = np.nan  # filtered points: empty bins
        msg.angle_min, msg.angle_increment = float(angle_min), float(increment)
        msg.angle_max = float(angle_min + (beams - 1) * increment)
        msg.scan_time = SCAN_PERIOD
        msg.time_increment = SCAN_PERIOD / beams
        msg.ranges = ranges.astype(np.float32).tolist()
        self.scan_pub.publish(msg)

    def report(self) -> None:
        with self.lock:
            self.step()
            line = {'t': time.monotonic(), 'pose': [float(v) for v in self.pose],
                    'cmd': list(self.cmd), 'cmds': self.cmds, 'cmd_t': self.cmd_t,
                    'collided': self.collided,
                    'clearance': self.clearance(), 'odom': self.odom_on}
        sys.stdout.write(json.dumps(line) + '\n')
        sys.stdout.flush()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--lidar', choices=('lds01', 'lds02'), default='lds01')
    parser.add_argument('--cylinder', nargs=3, type=float, metavar=('X', 'Y', 'R'))
    parser.add_argument('--twist', action='store_true',
                        help='subscribe Twist instead (enable_stamped_cmd_vel: false)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--reset-sleep', type=float, default=5.0,
                        help='s the reset service blocks the executor (turtlebot3_node: 5)')
    args = parser.parse_args(node_args('fake_tb3', sys.argv))

    def make_robot() -> FakeTurtleBot3:
        robot = FakeTurtleBot3(args)

        def freeze_odom(signum, frame) -> None:
            with robot.lock:
                robot.odom_on = False
        signal.signal(signal.SIGUSR1, freeze_odom)
        return robot
    return run_node('fake_tb3', make_robot, sys.argv, spin=FakeTurtleBot3.spin)


if __name__ == '__main__':
    sys.exit(main())
