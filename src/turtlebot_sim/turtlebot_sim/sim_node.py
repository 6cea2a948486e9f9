"""``ros2 run turtlebot_sim sim``: the PyBullet TurtleBot3 Burger as a ROS 2 node.

With no parameters it stands in for ROBOTIS's Jazzy turtlebot3_gazebo + ros_gz_bridge with the
Burger (all names relative, so a namespace gives one robot per namespace):

==========================  =========================  ===========================  ========
topic                       type                       QoS                          rate
==========================  =========================  ===========================  ========
``cmd_vel`` (sub)           geometry_msgs/TwistStamped reliable, depth 10           -
                            (Twist: cmd_vel_stamped
                            false)
``odom``                    nav_msgs/Odometry          reliable, volatile, depth 10 30 Hz
``scan``                    sensor_msgs/LaserScan      reliable, volatile, depth 10 5 Hz
``joint_states``            sensor_msgs/JointState     reliable, volatile, depth 10 30 Hz
``imu``                     sensor_msgs/Imu            reliable, volatile, depth 10 30 Hz
``robot_description``       std_msgs/String            reliable, transient local,   once
                                                       depth 1
``/clock``                  rosgraph_msgs/Clock        reliable, depth 10           per step
``/tf``                     tf2_msgs/TFMessage         reliable, depth 100          30 Hz
``/tf_static``              tf2_msgs/TFMessage         transient local, depth 1     once
``collision``               std_msgs/Bool              reliable, depth 10           per step
==========================  =========================  ===========================  ========

A reliable publisher reaches both reliable and best-effort subscribers. odom is ``odom`` ->
``base_footprint``; scan is in ``base_scan`` (its conventions set by ``lidar_model``: see
:mod:`turtlebot_sim.lidar_models`); joint_states carries ``wheel_left_joint`` and
``wheel_right_joint`` positions [rad] and velocities [rad/s] of the simulated wheels; imu is in
``imu_link`` (yaw orientation, yaw rate, forward/lateral acceleration and +g, with the
Burger's Gazebo noise; Gazebo samples it at 200 Hz, this sim once per step); /tf and
/tf_static need tf2_msgs, which has no PyPI wheel: without it one log line says TF is off.
``collision`` says whether the robot touched an obstacle during the step whose odom follows.
Service ``reset_simulation`` (std_srvs/Empty) puts the robot back at its start pose.

A cmd_vel publisher of the other message type, or best-effort where the sim subscribes
reliable, never reaches the sim: the node logs one error naming both sides and the parameter
to change, at startup and whenever such a publisher appears (checked every
``cmd_vel_check_period`` seconds).

Modes:
- ``realtime``: a wall-clock timer steps the physics at ``odom_rate`` (30 Hz) and publishes
  odom each step and scan at ``scan_rate`` (5 Hz); the last command holds until the next one
  (``cmd_timeout`` > 0 stops the robot when the last command is older than that).
- ``lockstep``: on startup and after every reset it publishes one odom and one scan of the
  initial state; every cmd_vel advances exactly ``control_period`` of sim time, then odom, scan
  (stamped with sim time) and /clock are published. A client waits for an odom whose stamp is
  newer than the last one it saw. While no command arrives the last state is republished every
  ``idle_republish_period`` wall seconds with unchanged stamps.

Both modes pace themselves on the steady clock, so the node runs the same with
``use_sim_time: true`` (which Gazebo-style launches set for every node), where it is the only
``/clock`` publisher.

Sim time is monotonic across resets: a reset takes one control period (so the post-reset odom
is newer than every earlier one).
"""
import argparse
import array
import dataclasses
import math
import sys
import time
from typing import Any, Dict, List, Optional, Set, Tuple

from builtin_interfaces.msg import Time as TimeMsg
from demo_recorder.node_skeleton import (
    dataclass_parameters, declare_parameters, EndpointNames, node_args, ParameterError, run_node,
)
from geometry_msgs.msg import TransformStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, LaserScan
from std_msgs.msg import Bool, String
from std_srvs.srv import Empty
from turtlebot_sim.bullet import BulletSim
from turtlebot_sim.description import (
    fixed_transforms, odom_transform, robot_description, Transform, URDF_PATH)
from turtlebot_sim.node_config import check_command, draw_start_pose, SimNodeConfig
from turtlebot_sim.types import ConfigError, SimState
from turtlebot_sim.wheel_odometry import WheelOdometry


NODE_NAME = 'turtlebot_sim'


def build_parser() -> argparse.ArgumentParser:
    fields = ', '.join(f.name for f in dataclasses.fields(SimNodeConfig))
    return argparse.ArgumentParser(
        prog='ros2 run turtlebot_sim sim',
        description='PyBullet TurtleBot3 Burger simulator node, a drop-in for the Gazebo '
                    'TurtleBot3 Burger: publishes odom, scan, joint_states, '
                    'robot_description, /clock (and /tf where tf2_msgs exists), subscribes '
                    'cmd_vel (TwistStamped), serves reset_simulation. Parameters (node '
                    '%s) come from --ros-args --params-file config/sim.yaml or -p key:=value: '
                    '%s.' % (NODE_NAME, fields),
        epilog='Example: ros2 run turtlebot_sim sim --ros-args -r __ns:=/robot1 '
               '-p mode:=lockstep -p world:=obstacle')


#: The node's parameters and their defaults: SimNodeConfig's fields.
PARAMETERS = dataclass_parameters(SimNodeConfig)


def sim_config(values: Dict[str, Any]) -> SimNodeConfig:
    """Return the config of parameter values (``declare_parameters``'s: lists become tuples)."""
    return SimNodeConfig(**{name: tuple(value) if isinstance(value, list) else value
                            for name, value in values.items()})


def main(args: Optional[List[str]] = None) -> int:
    argv = sys.argv if args is None else args
    build_parser().parse_args(node_args('sim', argv))
    return run_node('sim', SimNode, argv, on_exit=SimNode.close,
                    errors=(ConfigError, ParameterError))


#: What robot_state_publisher and RViz use for robot_description (and tf2 for /tf_static).
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
#: What the gz bridge gives its ROS publishers (and turtlebot3_node its odom): reliable,
#: volatile, keep last 10.
RELIABLE = QoSProfile(depth=10)
STAMPED_TYPE = 'geometry_msgs/msg/TwistStamped'
TWIST_TYPE = 'geometry_msgs/msg/Twist'
#: The Burger's simulated IMU noise (turtlebot3_gazebo model.sdf) and standard gravity.
IMU_GYRO_STD = 2e-4
IMU_ACCEL_STD = 1.7e-2
GRAVITY = 9.80665


def tf_message_type() -> Tuple[Any, str]:
    """Return (tf2_msgs TFMessage class or None, why TF is off or '')."""
    try:
        # optional: tf2_msgs comes with apt ROS; it has no PyPI wheel
        from tf2_msgs.msg import TFMessage
    except ImportError as error:
        return None, ('tf2_msgs is not importable (%s; it has no PyPI wheel: install the apt '
                      'package ros-jazzy-tf2-msgs)' % error)
    return TFMessage, ''


def _stamp(seconds: float) -> 'TimeMsg':
    nanos = int(round(seconds * 1e9))
    return TimeMsg(sec=nanos // 1_000_000_000, nanosec=nanos % 1_000_000_000)


class SimNode(Node):
    """The simulator node; see the module docstring for topics, modes and parameters."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.config = self._read_config()
        cfg = self.config
        period = cfg.control_period if cfg.mode == 'lockstep' else cfg.realtime_period
        start = cfg.start_pose or None
        self.sim = BulletSim(world=cfg.world, control_period=period, lidar=cfg.lidar,
                             lidar_noise_std=cfg.lidar_noise_std, seed=cfg.seed,
                             robot=cfg.robot, physics_timestep=cfg.physics_timestep,
                             solver_iterations=cfg.solver_iterations, start_pose=start,
                             solver=cfg.solver, lidar_model=cfg.lidar_model,
                             lidar_model_seed=cfg.seed)
        self.period = self.sim.substeps * self.sim.physics_timestep
        self._rng = np.random.default_rng(cfg.seed)
        self._limits = self.sim.robot.command_limits
        self._sim_time = 0.0                    # monotonic sim time [s] (never goes back)
        self._command = np.zeros(2)
        self._last_command_wall = -math.inf
        self._last_activity_wall = time.monotonic()
        self._steps = 0
        self._scan_every = max(1, int(round(cfg.odom_rate / cfg.scan_rate)))
        self._scan_time = self.period if cfg.mode == 'lockstep' else 1.0 / cfg.scan_rate
        self._odom_msg = self._make_odom_msg()
        self._wheel_odom = (WheelOdometry(self.sim.robot.wheel_radius,
                                          self.sim.robot.wheel_separation)
                            if cfg.odom_source == 'wheels' else None)
        self._wheel_odom_time = 0.0
        self._scan_msg = LaserScan()
        self._scan_msg.header.frame_id = cfg.scan_frame
        self._joints_msg = JointState(name=['wheel_left_joint', 'wheel_right_joint'])
        self._joints_msg.header.frame_id = 'base_link'
        self._clock_msg = Clock()
        self._imu_msg = self._make_imu_msg()
        self._imu_rng = np.random.default_rng(None if cfg.seed is None else cfg.seed + 1)
        self._last_v: Optional[float] = None
        self._warned_peers: Set[Tuple[bytes, str]] = set()
        self._names = EndpointNames()

        self.odom_pub = self.create_publisher(Odometry, 'odom', RELIABLE)
        self.scan_pub = (self.create_publisher(LaserScan, 'scan', RELIABLE)
                         if cfg.lidar else None)
        self.joints_pub = self.create_publisher(JointState, 'joint_states', RELIABLE)
        self.imu_pub = self.create_publisher(Imu, 'imu', RELIABLE)
        self.collision_pub = self.create_publisher(Bool, 'collision', 10)
        self.clock_pub = (self.create_publisher(Clock, '/clock', QoSProfile(depth=10))
                          if cfg.publish_clock else None)
        self.description_pub = self.create_publisher(String, 'robot_description', LATCHED)
        description = robot_description(URDF_PATH)
        self.description_pub.publish(String(data=description))
        self.tf_pub = self.tf_static_pub = None
        self._tf_type = None
        if cfg.publish_tf:
            self._tf_type, why_not = tf_message_type()
            if self._tf_type is None:
                self.get_logger().info('TF off: no /tf or /tf_static, because %s; odom still '
                                       'carries odom -> %s' % (why_not, cfg.base_frame))
            else:
                self.tf_pub = self.create_publisher(self._tf_type, '/tf', QoSProfile(depth=100))
                self.tf_static_pub = self.create_publisher(self._tf_type, '/tf_static', LATCHED)
                self.tf_static_pub.publish(self._tf_message(fixed_transforms(description),
                                                            _stamp(0.0)))
        self._cmd_type = STAMPED_TYPE if cfg.cmd_vel_stamped else TWIST_TYPE
        msg_type = TwistStamped if cfg.cmd_vel_stamped else Twist
        self.cmd_sub = self.create_subscription(msg_type, 'cmd_vel', self._on_cmd_vel,
                                                RELIABLE)
        self.reset_srv = self.create_service(Empty, 'reset_simulation', self._on_reset)
        # The sim makes time (it publishes /clock): its timers run on the steady clock, so
        # with use_sim_time (set for every node by Gazebo-style launches) they do not wait
        # for a /clock that only the sim itself would publish.
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        if cfg.mode == 'realtime':
            self.timer = self.create_timer(self.period, self._on_realtime_tick, clock=steady)
        else:
            self.timer = self.create_timer(min(cfg.idle_republish_period, 0.25),
                                           self._on_idle_tick, clock=steady)
        self.peer_timer = self.create_timer(cfg.cmd_vel_check_period, self.check_cmd_vel_peers,
                                            clock=steady)
        self._state = self._reset_robot()
        self._publish(self._state, scan=True)
        self.get_logger().info(
            'sim ready: mode %s, world %s, step %.4g s (%d x %.4g s physics), lidar %s '
            '(model %s, noise %.3g m), cmd_vel %s, start (%.3g, %.3g, %.3g), cmd_timeout %s' % (
                cfg.mode, self.sim.world.name, self.period, self.sim.substeps,
                self.sim.physics_timestep, 'on' if cfg.lidar else 'off', cfg.lidar_model,
                cfg.lidar_noise_std, 'TwistStamped' if cfg.cmd_vel_stamped else 'Twist',
                *self.sim.start_pose,
                '%g s' % cfg.cmd_timeout if cfg.cmd_timeout > 0 else 'none (hold)'))
        self.check_cmd_vel_peers()

    # -- parameters -------------------------------------------------------------------------
    def _read_config(self) -> SimNodeConfig:
        return sim_config(declare_parameters(self, PARAMETERS))

    # -- callbacks --------------------------------------------------------------------------
    def check_cmd_vel_peers(self) -> None:
        """Log one error per cmd_vel publisher whose type or QoS can never reach the sim."""
        topic = self.cmd_sub.topic_name
        now = time.monotonic()
        for info in self.get_publishers_info_by_topic(topic):
            gid = bytes(info.endpoint_gid)
            who = self._names.owner(info, now)
            if who is None:  # its node's name has not been discovered yet: next check
                continue
            kind, problem = '', ''
            if info.topic_type != self._cmd_type:
                fix = ('set the sim parameter cmd_vel_stamped:=%s (or make the publisher send %s)'
                       % ('false' if self.config.cmd_vel_stamped else 'true', self._cmd_type)
                       if info.topic_type in (STAMPED_TYPE, TWIST_TYPE) else
                       'publish %s (cmd_vel_stamped:=true) or %s (cmd_vel_stamped:=false)'
                       % (STAMPED_TYPE, TWIST_TYPE))
                kind = 'type'
                problem = ('cmd_vel type mismatch: %s publishes %s on %s but this sim '
                           'subscribes %s, so its commands never arrive: %s'
                           % (who, info.topic_type, topic, self._cmd_type, fix))
            elif info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT:
                kind = 'qos'
                problem = (
                    'cmd_vel QoS mismatch: %s publishes best_effort on %s but this sim '
                    'subscribes reliable (like turtlebot3_node), so its commands never '
                    'arrive: publish cmd_vel reliable' % (who, topic))
            if problem and (gid, kind) not in self._warned_peers:
                self._warned_peers.add((gid, kind))
                self.get_logger().error(problem)

    def _on_cmd_vel(self, msg: Any) -> None:
        twist = msg.twist if self.config.cmd_vel_stamped else msg
        lin, ang = twist.linear, twist.angular
        command, reason = check_command((lin.x, lin.y, lin.z), (ang.x, ang.y, ang.z),
                                        self._limits, self.config.reject_factor)
        if reason is not None:
            self.get_logger().warning('cmd_vel rejected: %s; the robot stops' % reason,
                                      throttle_duration_sec=1.0)
        self._command = command
        self._last_command_wall = time.monotonic()
        if self.config.mode == 'lockstep':
            self._advance(scan=True)

    def _on_realtime_tick(self) -> None:
        timeout = self.config.cmd_timeout
        if timeout > 0 and time.monotonic() - self._last_command_wall > timeout:
            self._command = np.zeros(2)
        self._advance(scan=(self._steps + 1) % self._scan_every == 0)

    def _on_idle_tick(self) -> None:
        now = time.monotonic()
        if now - self._last_activity_wall >= self.config.idle_republish_period:
            self._publish(self._state, scan=True, fresh=False)

    def _on_reset(self, request: Any, response: Any) -> Any:
        self._sim_time += self.period
        self._state = self._reset_robot()
        self._command = np.zeros(2)
        self._last_command_wall = -math.inf
        self._publish(self._state, scan=True)
        self.get_logger().info('reset_simulation: robot at (%.3f, %.3f, %.3f)'
                               % tuple(self._state.pose[0]))
        return response

    # -- simulation and publishing ----------------------------------------------------------
    def _reset_robot(self) -> SimState:
        cfg = self.config
        pose = draw_start_pose(self.sim.start_pose, cfg.start_randomization,
                               self._rng if cfg.randomize_start else None)
        self._last_v = None       # a reset teleports: no dv/dt across it on the imu
        state = self.sim.reset(poses=pose[None])
        if self._wheel_odom is not None:  # odom starts again from the reset pose
            self._wheel_odom.reset(state.pose[0], self.sim.wheel_joint_states()[0])
            self._wheel_odom_time = self._sim_time
        return state

    def _advance(self, scan: bool) -> None:
        self._state = self.sim.step(self._command[None])
        self._sim_time += self.period
        self._steps += 1
        self._publish(self._state, scan=scan)

    def _publish(self, state: SimState, scan: bool, fresh: bool = True) -> None:
        """Publish clock, collision, odom (+ /tf), joint_states and, if ``scan``, the scan.

        ``fresh`` False (a lockstep republish) repeats the last scan message unchanged, so a
        stochastic lidar model does not draw a new scan for the same state.
        """
        self._last_activity_wall = time.monotonic()
        stamp = _stamp(self._sim_time)
        if self.clock_pub is not None:
            self._clock_msg.clock = stamp
            self.clock_pub.publish(self._clock_msg)
        self.collision_pub.publish(Bool(data=bool(state.collision[0])))
        positions, velocities = self.sim.wheel_joint_states()
        odom = self._odom_msg
        odom.header.stamp = stamp
        pose, twist = state.pose[0], state.twist[0]
        if self._wheel_odom is not None:
            if fresh and self._sim_time > self._wheel_odom_time:
                self._wheel_odom.update(positions, self._sim_time - self._wheel_odom_time)
                self._wheel_odom_time = self._sim_time
            pose, twist = self._wheel_odom.pose, self._wheel_odom.twist
        x, y, yaw = (float(v) for v in pose)
        odom.pose.pose.position.x = x
        odom.pose.pose.position.y = y
        odom.pose.pose.orientation.z = math.sin(yaw / 2.0)
        odom.pose.pose.orientation.w = math.cos(yaw / 2.0)
        odom.twist.twist.linear.x = float(twist[0])
        odom.twist.twist.angular.z = float(twist[1])
        self.odom_pub.publish(odom)
        if self.tf_pub is not None:
            cfg = self.config
            self.tf_pub.publish(self._tf_message(
                [odom_transform((x, y, yaw), cfg.odom_frame, cfg.base_frame)], stamp))
        joints = self._joints_msg
        joints.header.stamp = stamp
        joints.position = [float(v) for v in positions]
        joints.velocity = [float(v) for v in velocities]
        self.joints_pub.publish(joints)
        self._publish_imu(state, stamp, fresh)
        if scan and self.scan_pub is not None and state.scan is not None:
            msg = self._scan_msg
            if fresh or not msg.ranges:
                fields = self.sim.laser_scan(state, self._scan_time)
                msg.ranges = array.array('f', fields.ranges.astype(np.float32).tobytes())
                msg.intensities = array.array('f', fields.intensities.astype(np.float32)
                                              .tobytes())
                msg.angle_min, msg.angle_max = fields.angle_min, fields.angle_max
                msg.angle_increment = fields.angle_increment
                msg.range_min, msg.range_max = fields.range_min, fields.range_max
                msg.time_increment, msg.scan_time = fields.time_increment, fields.scan_time
            msg.header.stamp = stamp
            self.scan_pub.publish(msg)

    def _tf_message(self, transforms: List[Transform], stamp: 'TimeMsg') -> Any:
        out = []
        for t in transforms:
            msg = TransformStamped()
            msg.header.stamp = stamp
            msg.header.frame_id = t.parent
            msg.child_frame_id = t.child
            msg.transform.translation.x, msg.transform.translation.y, \
                msg.transform.translation.z = t.translation
            rotation = msg.transform.rotation
            rotation.x, rotation.y, rotation.z, rotation.w = t.rotation
            out.append(msg)
        return self._tf_type(transforms=out)

    def _publish_imu(self, state: SimState, stamp: 'TimeMsg', fresh: bool) -> None:
        """Publish imu as Gazebo's TurtleBot3 IMU sensor does, once per step.

        Orientation: the base's yaw in the odom frame (the start frame). Angular velocity:
        the measured yaw rate. Linear acceleration in imu_link: forward dv/dt, lateral v
        omega, and +g up (an accelerometer at rest reads the ground's push). Gaussian noise
        as the Burger's model.sdf (gyro 2e-4 rad/s, accelerometer 1.7e-2 m/s^2).
        """
        msg = self._imu_msg
        msg.header.stamp = stamp
        yaw = float(state.pose[0, 2])
        v, omega = float(state.twist[0, 0]), float(state.twist[0, 1])
        if fresh or self._last_v is None:
            accel = 0.0 if self._last_v is None else (v - self._last_v) / self.period
            self._last_v = v
            gyro = self._imu_rng.normal(0.0, IMU_GYRO_STD, 3)
            acc = self._imu_rng.normal(0.0, IMU_ACCEL_STD, 3)
            msg.orientation.z, msg.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
            msg.angular_velocity.x, msg.angular_velocity.y = float(gyro[0]), float(gyro[1])
            msg.angular_velocity.z = omega + float(gyro[2])
            msg.linear_acceleration.x = accel + float(acc[0])
            msg.linear_acceleration.y = v * omega + float(acc[1])
            msg.linear_acceleration.z = GRAVITY + float(acc[2])
        self.imu_pub.publish(msg)

    def _make_imu_msg(self) -> 'Imu':
        msg = Imu()
        msg.header.frame_id = 'imu_link'
        msg.orientation_covariance = np.diag([1e-6, 1e-6, 1e-6]).ravel()
        msg.angular_velocity_covariance = (IMU_GYRO_STD ** 2 * np.eye(3)).ravel()
        msg.linear_acceleration_covariance = (IMU_ACCEL_STD ** 2 * np.eye(3)).ravel()
        return msg

    def _make_odom_msg(self) -> 'Odometry':
        msg = Odometry()
        msg.header.frame_id = self.config.odom_frame
        msg.child_frame_id = self.config.base_frame
        # Ground-truth odometry (x, y, yaw); the unused dimensions are marked unknown.
        pose_cov = np.diag([1e-5, 1e-5, 1e12, 1e12, 1e12, 1e-3]).ravel()
        twist_cov = np.diag([1e-5, 1e-5, 1e12, 1e12, 1e12, 1e-3]).ravel()
        msg.pose.covariance = pose_cov
        msg.twist.covariance = twist_cov
        return msg

    def close(self) -> None:
        """Stop the physics client."""
        self.sim.close()


if __name__ == '__main__':
    sys.exit(main())
