"""``ros2 run logo_agent policy``: drive a robot with a trained policy.

Subscribes ``odom`` (nav_msgs/Odometry) and ``scan`` (sensor_msgs/LaserScan), both
best effort (sensor-data QoS: receives reliable and best-effort publishers alike), and
``goal_pose`` (geometry_msgs/PoseStamped, RViz's goal tool; it replaces the waypoint list).
Publishes ``cmd_vel`` (parameter ``cmd_vel_topic``; geometry_msgs/TwistStamped, the Jazzy
TurtleBot3 bringup's type, or Twist with ``cmd_vel_stamped: false``; reliable, depth 10) and
``~/status`` (std_msgs/String, JSON, transient-local). Serves ``~/reload``
(std_srvs/Trigger) and, with ``checkpoint_topic`` set, reloads whenever a new path is
published there (the learner's latched checkpoint topic).
Inference is numpy only (:mod:`logo_agent.core.inference`).

On a real TurtleBot3 running ROBOTIS's bringup only ``task`` and ``waypoints`` need setting.

Parameters (config/policy.yaml):
  checkpoint       '' = the shipped policy for the task (pretrained/), else a .npz, .pt or
                   run directory (.pt needs torch)
  task             'waypoint' or 'obstacle' (or a task YAML path); the policy must match it
  control_rate     Hz of the control timer (node clock: follows /clock with use_sim_time)
  trigger          'timer' (control_rate) or 'odom' (one command per odom message; the
                   lowest latency, and the mode for lockstep simulators)
  sensor_timeout   s; stale odom/scan -> zero command
  waypoints        [x1, y1, x2, y2, ...]: odom-frame positions, tracked in order, reached
                   from whatever pose the robot starts in (a real robot's odom starts at
                   (0, 0, 0) facing +x, so [1.0, 0.0] is 1 m straight ahead)
  odom_frame       the frame goals must be in: a goal_pose in any other frame is refused
                   (an empty frame_id is taken as the odom frame; a leading '/' is ignored)
  goal_tolerance   m per axis (<= 0: the task's)
  goal_timeout     s to reach each waypoint, else stop ('goal timeout'); 0 = no limit
  max_linear, max_angular   clamp of the command
  stop_distance, stop_half_angle   front stop: no forward motion while a scan return within
                   +-stop_half_angle degrees ahead is closer than stop_distance m (0 = off)
  cmd_vel_stamped, cmd_vel_frame_id   (TwistStamped: header.stamp = the stamp of the odom
                   the command answers, so bags align commands and states exactly)
  cmd_vel_topic    the topic the node drives on ('cmd_vel'; behind twist_mux its input,
                   'cmd_vel_policy')
  robot_cmd_vel_topic   the robot's own command topic when cmd_vel_topic is a mux input
                   ('cmd_vel'; '' = cmd_vel_topic). The final zero goes there too, the node
                   drives only while cmd_vel_topic has a subscriber, and the type of every
                   endpoint there is checked. Choose both topics by parameter, not by a remap:
                   ``-r cmd_vel:=cmd_vel_policy`` rewrites both (refused with this set)
  mux_timeout      s: behind a mux, while driving, nothing at all heard on
                   robot_cmd_vel_topic for this long means the mux is gone (a crash gives
                   no goodbye): the node sends its zero there and stops until traffic returns
  odom_jump_distance, odom_jump_angle, odom_gap, odom_settle   odom continuity (trigger
                   timer): a step longer than max_linear * dt + odom_jump_distance m, a turn
                   larger than max_angular * dt + odom_jump_angle rad, or odom_gap s without
                   odom (an odometry reset) stops the robot ('odom jump' / 'odom gap') until
                   odom_settle s of continuous odom followed. Off with trigger odom (lockstep
                   simulators, whose resets are the experiment's own)
  graph_check_period   s between looks at the ROS graph for endpoints that cannot talk to
                   this node (another type on cmd_vel/odom/scan, or QoS that cannot match):
                   each new one is logged once as an error naming both sides and the fix
  checkpoint_topic topic of checkpoint paths to hot-reload from ('' = off)
  action_selection 'auto' (default: the policy's own stamp, written when it was shipped
                   from evaluating both; 'argmax' without one), 'argmax' (deterministic) or
                   'sample' (from the policy, seeded by seed)

Commands: while driving, one per control tick. When there is nothing to do (no goal, the
last waypoint reached, stale or invalid sensor data, an odom jump or gap, goal timeout) the
node sends ONE zero command and then nothing until there is something to do, so a teleop
node can take over without a fight; stale or invalid data while driving stops the robot at
once. On shutdown (SIGINT, SIGTERM, SIGHUP) a zero goes to cmd_vel_topic and to
robot_cmd_vel_topic, so the stop never depends on a mux that may be exiting at the same
moment; so does one when cmd_vel_topic loses its last subscriber (the mux exited). A robot
holds its last command (turtlebot3_node and OpenCR have no timeout): if this process dies
without a shutdown (SIGKILL, power), nothing of it stops the robot, which is what a command
multiplexer with a timeout and a zero publisher in front of the robot is for.
"""
import argparse
import json
import math
import os
import signal
import sys
import time
from typing import Dict, List, Optional, Set, Tuple

from demo_recorder.node_skeleton import (
    declare_parameters, EndpointNames, node_args, node_parser, NUMBERS, run_node,
)
from demo_recorder.reader import yaw_from_quaternion
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from logo_agent.core.inference import InferenceError, NumpyPolicy
from logo_agent.core.paths import pretrained
from logo_agent.tasks import load_task, Scan
from logo_agent.tasks.controller import (
    ControllerConfig, Decision, parse_waypoints, PolicyController,
)
from logo_agent.tasks.odom_watch import OdomWatch, OdomWatchConfig
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, qos_check_compatible, qos_profile_sensor_data,
    QoSCompatibility, QoSProfile, ReliabilityPolicy,
)
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String
from std_srvs.srv import Trigger


def default_checkpoint(task: str) -> str:
    """Return the shipped policy for a task: the LOGO one if present, else the behavior one."""
    for name in (f'{task}_logo.npz', f'{task}_behavior.npz'):
        if pretrained(name).is_file():
            return str(pretrained(name))
    return ''


def build_parser() -> argparse.ArgumentParser:
    return node_parser('ros2 run logo_agent policy', 'Drive a robot with a trained policy: '
                       'odom, scan, goal_pose in; cmd_vel out.', 'config/policy.yaml', 'policy')


def _stamp_ns(stamp) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: cmd_vel: reliable, volatile, depth 10 (turtlebot3_node subscribes that way).
COMMAND_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
ODOM_TYPE = 'nav_msgs/msg/Odometry'
SCAN_TYPE = 'sensor_msgs/msg/LaserScan'
TWIST_TYPE = 'geometry_msgs/msg/Twist'
TWIST_STAMPED_TYPE = 'geometry_msgs/msg/TwistStamped'


def _qos_text(qos) -> str:
    """Return 'reliable/volatile' for a QoS profile (the graph does not carry depths)."""
    def name(policy) -> str:
        return getattr(policy, 'name', str(policy)).lower()
    return f'{name(qos.reliability)}/{name(qos.durability)}'


#: The node's parameters and their defaults.
#: With no params file these are what runs, so every safety stop is on by default.
PARAMETERS = {
    'checkpoint': '', 'task': 'waypoint', 'control_rate': 10.0, 'trigger': 'timer',
    'sensor_timeout': 0.5, 'waypoints': NUMBERS, 'goal_tolerance': 0.0, 'goal_timeout': 60.0,
    'max_linear': 0.22, 'max_angular': 2.84, 'stop_distance': 0.18, 'stop_half_angle': 30.0,
    'odom_frame': 'odom', 'cmd_vel_stamped': True, 'cmd_vel_frame_id': '',
    'cmd_vel_topic': 'cmd_vel', 'robot_cmd_vel_topic': '', 'mux_timeout': 0.5,
    'odom_jump_distance': 0.1, 'odom_jump_angle': 0.5, 'odom_gap': 0.5, 'odom_settle': 0.5,
    'graph_check_period': 1.0, 'checkpoint_topic': '', 'action_selection': 'auto', 'seed': 0,
}


class PolicyNode(Node):
    """Thin plumbing around PolicyController."""

    def __init__(self) -> None:
        super().__init__('policy')
        params = declare_parameters(self, PARAMETERS)

        self.task = load_task(params['task'])
        self.odom_watch = OdomWatch(OdomWatchConfig(
            max_linear=params['max_linear'], max_angular=params['max_angular'],
            jump_distance=params['odom_jump_distance'], jump_angle=params['odom_jump_angle'],
            gap=params['odom_gap'], settle=params['odom_settle']))
        self.controller = PolicyController(self.task, ControllerConfig(
            sensor_timeout=params['sensor_timeout'], max_linear=params['max_linear'],
            max_angular=params['max_angular'], goal_tolerance=params['goal_tolerance'],
            goal_timeout=params['goal_timeout'], stop_distance=params['stop_distance'],
            stop_half_angle=params['stop_half_angle'],
            action_selection=params['action_selection'], seed=params['seed']))
        waypoints = params['waypoints']
        if waypoints:
            self.controller.set_goals(parse_waypoints(waypoints))
        self.trigger = params['trigger']
        if self.trigger not in ('timer', 'odom'):
            raise ValueError(f"parameter trigger: expected 'timer' or 'odom', got "
                             f'{self.trigger!r}')
        rate = params['control_rate']
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f'parameter control_rate: expected a positive rate, got {rate}')
        self.stamped = params['cmd_vel_stamped']
        self.frame_id = params['cmd_vel_frame_id']
        self.odom_frame = params['odom_frame'].lstrip('/')
        if not self.odom_frame:
            raise ValueError("parameter odom_frame: expected a frame name such as 'odom'")
        graph_period = params['graph_check_period']
        if not (math.isfinite(graph_period) and graph_period > 0):
            raise ValueError(f'parameter graph_check_period: expected positive seconds, got '
                             f'{graph_period}')
        #: The last decision (None until the first control tick).
        self.decision: Optional[Decision] = None
        #: The stamp of the last odom: the commands that answer it carry it (None before any).
        self._odom_stamp = None
        self.policy_path = ''
        self.reloads = 0
        self.last_error = ''
        self.commands_sent = 0
        self._last_status = None
        self._stop_sent = False  # the one zero command of the current stop went out
        self._warned_no_scan = False
        self._graph_problems: Set[str] = set()
        self._names = EndpointNames()
        self.graph_errors: List[str] = []
        self.load_policy(params['checkpoint'] or default_checkpoint(
            self.task.config.name))
        if self.controller.policy is None:
            raise ValueError(f'no policy: {self.last_error}')

        # QoS overrides (qos_overrides./<topic>.<publisher|subscription>.<policy>) let a
        # user meet an unusual robot; the graph check names them.
        overridable = QoSOverridingOptions.with_default_policies()
        cmd_type = TwistStamped if self.stamped else Twist
        cmd_topic = params['cmd_vel_topic']
        robot_topic = params['robot_cmd_vel_topic'] or cmd_topic
        if not cmd_topic:
            raise ValueError('parameter cmd_vel_topic: expected a topic name such as '
                             "'cmd_vel'")
        self.cmd_pub = self.create_publisher(cmd_type, cmd_topic, COMMAND_QOS,
                                             qos_overriding_options=overridable)
        # The robot's own command topic, when cmd_vel_topic is a mux input: the final stop
        # goes there as well, so it never depends on the mux outliving this node.
        self.robot_pub = None
        remapped = self.cmd_pub.topic_name != self.resolve_topic_name(cmd_topic,
                                                                      only_expand=True)
        if params['robot_cmd_vel_topic'] and (
                remapped or self.resolve_topic_name(robot_topic) == self.cmd_pub.topic_name):
            raise ValueError(
                f'parameters cmd_vel_topic {cmd_topic!r} and robot_cmd_vel_topic '
                f'{robot_topic!r}: a remap sends the commands to {self.cmd_pub.topic_name}, '
                f'and it rewrites the robot topic too: drop the remap and set the topics with '
                f'-p cmd_vel_topic:=... -p robot_cmd_vel_topic:=...')
        if remapped:
            self.get_logger().warning(
                f'cmd_vel_topic {cmd_topic!r} is remapped to {self.cmd_pub.topic_name}: if '
                f'that is a mux input, set -p cmd_vel_topic:=<input> -p robot_cmd_vel_topic:='
                f"<the robot's topic> instead, so that the final zero reaches the robot")
        if robot_topic != cmd_topic:
            self.robot_pub = self.create_publisher(cmd_type, robot_topic, COMMAND_QOS)
        self._output_lost = False  # cmd_vel_topic lost its subscriber (mux gone)
        self.mux_timeout = params['mux_timeout']
        if not (math.isfinite(self.mux_timeout) and self.mux_timeout > 0):
            raise ValueError(f'parameter mux_timeout: expected positive seconds, got '
                             f'{self.mux_timeout}')
        # Behind a mux, whatever it forwards arrives on the robot's topic; silence there
        # while this node drives means the mux is gone.
        self._robot_heard = self._driving_since = self._robot_sent = -math.inf
        if self.robot_pub is not None:  # best effort: hears reliable and best-effort muxes
            self.create_subscription(cmd_type, robot_topic, self.on_robot_cmd,
                                     qos_profile_sensor_data)
        self.status_pub = self.create_publisher(String, '~/status', LATCHED)
        self._inputs: Dict[str, Tuple[str, str]] = {}
        sub = self.create_subscription(Odometry, 'odom', self.on_odom, qos_profile_sensor_data,
                                       qos_overriding_options=overridable)
        self._inputs['odom'] = (ODOM_TYPE, sub.topic_name)
        self.scan_subscribed = (self.task.config.uses_lidar
                                or self.controller.config.stop_distance > 0)
        if self.scan_subscribed:
            sub = self.create_subscription(LaserScan, 'scan', self.on_scan,
                                           qos_profile_sensor_data,
                                           qos_overriding_options=overridable)
            self._inputs['scan'] = (SCAN_TYPE, sub.topic_name)
        self.create_subscription(PoseStamped, 'goal_pose', self.on_goal, 10)
        self.create_service(Trigger, '~/reload', self.on_reload)
        topic = params['checkpoint_topic']
        if topic:
            self.create_subscription(String, topic, self.on_checkpoint, LATCHED)
        if self.trigger == 'timer':
            self.create_timer(1.0 / rate, self.tick)
        # A wall-clock watchdog: stops the robot when sensors go quiet even if the node
        # clock (sim time) stands still, and keeps the executor waking for Ctrl-C.
        self._odom_wall = self._scan_wall = -math.inf
        self.create_timer(min(0.1, self.controller.config.sensor_timeout / 2),
                          self.watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(1.0, self.publish_status)
        self.create_timer(graph_period, self.check_graph,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        route = (f' on {self.cmd_pub.topic_name}, stop also on {self.robot_pub.topic_name}'
                 if self.robot_pub is not None else f' on {self.cmd_pub.topic_name}')
        self.get_logger().info(
            f'policy {self.policy_path} ({self.controller.action_selection} actions) for task '
            f'{self.task.config.name!r}, '
            f'{len(self.controller.goals)} waypoint(s) in frame {self.odom_frame!r}, trigger '
            f'{self.trigger}, cmd_vel {TWIST_STAMPED_TYPE if self.stamped else TWIST_TYPE}'
            f'{route}')

    # -- policy ---------------------------------------------------------------------
    def load_policy(self, path: str) -> bool:
        if not path:
            self.last_error = ('no checkpoint given and no shipped policy for task '
                               f'{self.task.config.name!r}: set the checkpoint parameter')
            return False
        cfg = self.task.config
        path = str(path)
        if path.endswith('.pt') and os.path.isfile(path[:-3] + '.npz'):
            try:  # a torch-free robot reads the numpy export next to the checkpoint
                import torch  # noqa: F401
            except ImportError:
                path = path[:-3] + '.npz'
        try:
            policy = NumpyPolicy.load(path, expect_obs_dim=cfg.observation_dim,
                                      expect_task=cfg.name,
                                      expect_actions=len(cfg.actions),
                                      expect_frame=cfg.frame)
            if policy.discrete and policy.action_table is None:
                # Trainer checkpoints may omit the table: the task's is the contract.
                policy = policy.with_meta(action=dict(
                    policy.meta.get('action', {}), table=cfg.action_table.tolist()))
        except (InferenceError, ImportError, OSError) as err:
            self.last_error = str(err).splitlines()[0]
            if self.controller.policy is not None:
                self.get_logger().error(f'reload refused, keeping the current policy: '
                                        f'{self.last_error}')
            return False
        self.controller.policy = policy
        self.policy_path = str(path)
        self.last_error = ''
        return True

    def on_reload(self, request, response):
        path = self.get_parameter('checkpoint').value or self.policy_path
        response.success = self.load_policy(path)
        if response.success:
            self.reloads += 1
        response.message = self.policy_path if response.success else self.last_error
        self.publish_status(force=True)
        return response

    def on_checkpoint(self, msg) -> None:
        # Every message is a new checkpoint, even at the same path (latest.pt rewritten).
        if msg.data and self.load_policy(msg.data):
            self.reloads += 1
            self.get_logger().info(f'reloaded policy {msg.data} '
                                   f'({self.controller.action_selection} actions)')
        self.publish_status(force=True)

    # -- sensors and goals ----------------------------------------------------------
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_odom(self, msg) -> None:
        pose = msg.pose.pose
        self._odom_wall = time.monotonic()
        self._odom_stamp = msg.header.stamp
        q = pose.orientation
        xy_yaw = (pose.position.x, pose.position.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
        if self.trigger == 'timer' and all(math.isfinite(v) for v in xy_yaw):
            event = self.odom_watch.update(xy_yaw, self._odom_wall)
            if event:
                self.get_logger().warning(
                    f'{event} (an odometry reset?): stopped; driving again after '
                    f'{self.odom_watch.config.settle:g} s of continuous odom')
        self.controller.on_odom(xy_yaw, self.now(), _stamp_ns(msg.header.stamp))
        if self.trigger == 'odom':
            self.tick()

    def on_scan(self, msg) -> None:
        self._scan_wall = time.monotonic()
        self.controller.on_scan(Scan.from_laser_scan(msg), self.now(),
                                _stamp_ns(msg.header.stamp))

    def on_goal(self, msg) -> None:
        """Take a goal_pose (odom frame; an empty frame_id counts as the odom frame)."""
        frame = msg.header.frame_id.lstrip('/')
        if frame and frame != self.odom_frame:
            self.last_error = (f'goal_pose refused: its frame is {msg.header.frame_id!r}, goals '
                               f'are positions in {self.odom_frame!r} (parameter odom_frame); '
                               f'send it in {self.odom_frame!r} (RViz: Fixed Frame '
                               f'{self.odom_frame})')
            self.get_logger().error(self.last_error)
            self.publish_status(force=True)
            return
        goal = (msg.pose.position.x, msg.pose.position.y)
        if not all(math.isfinite(v) for v in goal):
            self.last_error = 'goal_pose refused: its position is not finite'
            self.get_logger().error(self.last_error)
            self.publish_status(force=True)
            return
        self.last_error = ''
        self.controller.set_goals([goal])
        self.get_logger().info(f'new goal ({goal[0]:.2f}, {goal[1]:.2f}) in '
                               f'{self.odom_frame!r}')
        # Something to do again: decide now (a stopped robot gets at most one more zero,
        # which also lets a lockstep simulator step and report fresh odom).
        self._stop_sent = False
        self.tick()
        self.publish_status(force=True)

    # -- graph ----------------------------------------------------------------------
    def _is_self(self, info) -> bool:
        return (info.node_name == self.get_name()
                and info.node_namespace.rstrip('/') == self.get_namespace().rstrip('/'))

    def _owner(self, info) -> Optional[str]:
        """Return the endpoint's node as text, or None until its name is discovered."""
        return self._names.owner(info)

    def graph_problems(self) -> List[str]:
        """Return one line per endpoint on cmd_vel, odom or scan that cannot talk to us."""
        problems = []
        ours = TWIST_STAMPED_TYPE if self.stamped else TWIST_TYPE
        other = TWIST_TYPE if self.stamped else TWIST_STAMPED_TYPE
        topic = self.cmd_pub.topic_name
        # Both sides' QoS as the graph reports them (local profiles spell 'no deadline'
        # differently from discovered ones, so they must not be mixed).
        mine = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)
                if self._is_self(i)]
        if not mine:  # our own publisher not discovered yet: check next time
            return problems
        ours_qos = mine[0]
        for info in self.get_subscriptions_info_by_topic(topic):
            if self._is_self(info):
                continue
            who = self._owner(info)
            if who is None:  # its node's name is not discovered yet: next check
                continue
            if info.topic_type != ours:
                flag = str(not self.stamped).lower()
                fix = (f"set this node's parameter cmd_vel_stamped: {flag}"
                       if info.topic_type == other
                       else f'remap cmd_vel to a topic that takes {ours}')
                problems.append(
                    f'{topic}: this node publishes {ours}, {who} subscribes '
                    f'{info.topic_type}: the robot will not move; {fix} (on a TurtleBot3 '
                    f"the bringup's enable_stamped_cmd_vel picks the type: true = "
                    f'TwistStamped)')
                continue
            compatible, reason = qos_check_compatible(ours_qos, info.qos_profile)
            if compatible == QoSCompatibility.ERROR:
                problems.append(
                    f'{topic}: QoS cannot match: this node publishes '
                    f'{_qos_text(ours_qos)}, {who} subscribes '
                    f"{_qos_text(info.qos_profile)} ({reason.strip()}); set this node's "
                    f'qos_overrides.{topic}.publisher.* parameters to match')
        for name, (msgtype, topic) in self._inputs.items():
            # Our subscription's QoS as in effect (after any qos_overrides), from the graph.
            mine = [i.qos_profile for i in self.get_subscriptions_info_by_topic(topic)
                    if self._is_self(i) and i.topic_type == msgtype]
            if not mine:
                continue
            ours_qos = mine[0]
            for info in self.get_publishers_info_by_topic(topic):
                if self._is_self(info):
                    continue
                who = self._owner(info)
                if who is None:
                    continue
                if info.topic_type != msgtype:
                    problems.append(
                        f'{topic}: this node subscribes {msgtype}, {who} publishes '
                        f'{info.topic_type}: no data will arrive; remap {name} to the '
                        f"robot's {msgtype} topic (--ros-args -r {name}:=<topic>)")
                    continue
                compatible, reason = qos_check_compatible(info.qos_profile, ours_qos)
                if compatible == QoSCompatibility.ERROR:
                    problems.append(
                        f'{topic}: QoS cannot match: {who} publishes '
                        f'{_qos_text(info.qos_profile)}, this node subscribes '
                        f"{_qos_text(ours_qos)} ({reason.strip()}); set this node's "
                        f'qos_overrides.{topic}.subscription.* parameters to match (best '
                        f'effort receives every publisher)')
        return problems

    def robot_topic_problems(self) -> List[str]:
        """Return one line per endpoint of another type where the commands end up.

        Behind a mux that is the robot's own topic: the mux's output publisher and the base's
        subscription there must both carry this node's type, or nothing (not even the stop
        this node sends there) reaches the robot.
        """
        if self.robot_pub is None:
            return []
        ours = TWIST_STAMPED_TYPE if self.stamped else TWIST_TYPE
        other = TWIST_TYPE if self.stamped else TWIST_STAMPED_TYPE
        topic = self.robot_pub.topic_name
        flag = str(not self.stamped).lower()
        fix = (f"make every side agree: set this node's cmd_vel_stamped: {flag} and "
               f"twist_mux's use_stamped: {flag}, or the bringup's enable_stamped_cmd_vel: "
               f'{str(self.stamped).lower()} (true = TwistStamped; turtlebot3 2.2.6 and later)')
        problems = []
        endpoints = ([('subscribes', i) for i in self.get_subscriptions_info_by_topic(topic)]
                     + [('publishes', i) for i in self.get_publishers_info_by_topic(topic)])
        for verb, info in endpoints:
            if self._is_self(info) or info.topic_type == ours:
                continue
            who = self._owner(info)
            if who is None:
                continue
            problems.append(
                f'{topic} (where the commands of {self.cmd_pub.topic_name} end up): this node '
                f'sends {ours}, {who} {verb} {info.topic_type}: the robot will not get them; '
                + (fix if info.topic_type == other else f'remap {who} to a {ours} topic'))
        return problems

    def check_graph(self) -> None:
        """Log each new incompatible endpoint once, as an error naming both sides."""
        current = set(self.graph_problems()) | set(self.robot_topic_problems())
        for problem in sorted(current - self._graph_problems):
            self.get_logger().error(problem)
        if current != self._graph_problems:
            self._graph_problems = current
            self.graph_errors = sorted(current)
            self.publish_status(force=True)

    # -- control --------------------------------------------------------------------
    def publish_command(self, v: float, w: float, publisher=None) -> None:
        if self.stamped:
            msg = TwistStamped()
            # The stamp of the odom this command answers: a recorder's reader pairs command
            # and state exactly by header stamps. Before any odom (the stop sent at start)
            # it answers no state: a zero stamp, never the node clock, which may not be the
            # odom's clock (a simulator's time without use_sim_time).
            if self._odom_stamp is not None:
                msg.header.stamp = self._odom_stamp
            msg.header.frame_id = self.frame_id
            twist = msg.twist
        else:
            msg = twist = Twist()
        twist.linear.x = float(v)
        twist.angular.z = float(w)
        (publisher or self.cmd_pub).publish(msg)
        if publisher is not None and publisher is self.robot_pub:
            self._robot_sent = time.monotonic()
        self.commands_sent += 1

    def on_robot_cmd(self, msg) -> None:
        now = time.monotonic()
        if now - self._robot_sent > OWN_ECHO:  # not the echo of this node's own zero
            self._robot_heard = now

    def _output_problem(self) -> str:
        """Return why commands on a mux input cannot reach the robot now, or ''.

        Only with robot_cmd_vel_topic set: cmd_vel_topic has no subscriber (the mux exited),
        or nothing arrived on the robot's topic for mux_timeout s while this node drove (the
        mux died without a word). When a problem begins, a zero goes straight to the robot.
        """
        if self.robot_pub is None:
            return ''
        now = time.monotonic()
        problem = ''
        if self.cmd_pub.get_subscription_count() == 0:
            problem = f'no subscriber on {self.cmd_pub.topic_name}'
        elif now - max(self._robot_heard, self._driving_since) > self.mux_timeout:
            problem = f'nothing forwarded to {self.robot_pub.topic_name}'
        if problem and not self._output_lost:
            self._output_lost = True
            self.publish_command(0.0, 0.0, self.robot_pub)
            self.get_logger().warning(
                f'{problem} (is twist_mux running?): sent a zero to '
                f'{self.robot_pub.topic_name}; driving again once the mux is back')
        elif not problem and self._output_lost and now - self._robot_heard < self.mux_timeout:
            self._output_lost = False  # the mux is back: it forwards (the idle zeros) again
        return problem if self._output_lost else ''

    def decide(self) -> Decision:
        """Return the controller's decision, overruled by the node's own stops."""
        decision = self.controller.decide(self.now())
        reason = self.odom_watch.holding(time.monotonic()) or (
            self._output_problem() if decision.driving else '')
        if reason and decision.driving:
            decision = Decision((0.0, 0.0), False, reason, decision.goal_index,
                                decision.goal)
        return decision

    def tick(self) -> None:
        """Decide and command: every tick while driving, one zero when a stop begins."""
        decision = self.decide()
        self.decision = decision
        if decision.driving:
            if self._stop_sent or not math.isfinite(self._driving_since):
                self._driving_since = time.monotonic()
            self.publish_command(*decision.command)
            self._stop_sent = False
            if (self.scan_subscribed and not self.controller.needs_scan()
                    and not self._warned_no_scan):
                self._warned_no_scan = True
                self.get_logger().warning(
                    f'driving without a scan on {self._inputs["scan"][1]}: the front stop '
                    '(stop_distance) is off until one arrives')
        elif not self._stop_sent:
            self.publish_command(0.0, 0.0)
            self._stop_sent = True
        self.publish_status()

    def watchdog(self) -> None:
        """Stop at once when sensors go quiet by the wall clock, even if sim time stands still.

        In odom-trigger mode, also drive when what the last odom's tick lacked arrived.
        """
        timeout = self.controller.config.sensor_timeout
        wall = time.monotonic()
        reason = None
        if wall - self._odom_wall > timeout:
            reason = 'odom stale'
        elif self.controller.needs_scan() and wall - self._scan_wall > timeout:
            reason = 'scan stale'
        elif self.trigger == 'odom':
            decision = self.decide()
            previous = self.decision
            if decision.driving and previous is not None and not previous.driving:
                # What the last odom's tick lacked (a scan, say) arrived after it: drive
                # now. Otherwise a lockstep sim, which steps only on a command, waits.
                self.tick()
            return
        if reason is None:
            previous = self.decision
            if previous is not None and previous.driving and self._output_problem():
                self.tick()  # the mux went away between two control ticks: stop now
            return
        if not self._stop_sent:
            self.publish_command(0.0, 0.0)
            self._stop_sent = True
        self.decision = Decision((0.0, 0.0), False, reason, self.controller.goal_index,
                                 self.controller.current_goal)
        self.publish_status()

    def stop(self) -> None:
        """Send the final zero (shutdown) and give DDS a moment to deliver it.

        Behind a mux the zero also goes straight to the robot's topic: a Ctrl-C in the
        terminal of ``ros2 launch`` reaches the mux at the same moment, and a mux that has
        exited forwards nothing. A second zero follows there after STOP_REPEAT s, in case
        the mux forwarded a last command of ours after the first one.
        """
        publishers = [self.cmd_pub] + ([self.robot_pub] if self.robot_pub else [])
        for pub in publishers:
            self.publish_command(0.0, 0.0, pub)
        self._wait_acked(publishers, 1.0)
        if self.robot_pub is not None:
            time.sleep(STOP_REPEAT)
            self.publish_command(0.0, 0.0, self.robot_pub)
            self._wait_acked([self.robot_pub], 0.5)

    @staticmethod
    def _wait_acked(publishers, seconds: float) -> None:
        for pub in publishers:
            try:
                pub.wait_for_all_acked(Duration(seconds=seconds / len(publishers)))
            except Exception:  # noqa: BLE001 - older rmw without acks: best effort
                time.sleep(0.1)

    def publish_status(self, force: bool = False) -> None:
        decision = self.decision
        status = {
            'state': 'driving' if decision is not None and decision.driving else 'stopped',
            'reason': decision.reason if decision is not None else 'starting',
            'goal_index': self.controller.goal_index,
            'num_goals': len(self.controller.goals),
            'goal': list(self.controller.current_goal or []),
            'policy': self.policy_path, 'reloads': self.reloads,
            'error': self.last_error, 'graph_errors': list(self.graph_errors),
        }
        key = json.dumps(status, sort_keys=True)
        if force or key != self._last_status or decision is None:
            self._last_status = key
            self.status_pub.publish(String(data=key))


#: s between the final zero and its repetition on the robot's topic (behind a mux).
STOP_REPEAT = 0.15
#: s after this node sent on the robot's topic in which what arrives there is its own echo.
OWN_ECHO = 0.1


def main(args: Optional[List[str]] = None) -> int:
    argv = sys.argv if args is None else args
    build_parser().parse_args(node_args('policy', argv))
    # SIGTERM and SIGHUP (its terminal closed) stop the robot as Ctrl-C does, with the ROS
    # context still up for the final zero (PolicyNode.stop).
    return run_node('policy', PolicyNode, argv, on_exit=PolicyNode.stop,
                    stop_signals=(signal.SIGTERM, signal.SIGHUP))


if __name__ == '__main__':
    sys.exit(main())
