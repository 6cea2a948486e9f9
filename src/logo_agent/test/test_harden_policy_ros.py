"""Hardening of the policy node across processes: bad sensors, odd goals, bad reloads.

A scripted test-side rclpy node plays the robot (odom and scan publisher, cmd_vel and status
listener); the policy node runs as its installed executable. Whatever arrives, the node must
stay alive, and the robot must be stopped (zero command) or keep driving with the old policy.
"""
import json
import math
import os
from pathlib import Path
import pickle
import subprocess
import sys
import threading
import time

from demo_recorder.node_skeleton import EndpointNames, NAME_GRACE
from demo_recorder.recipe import stop_processes
from logo_agent.core.inference import NumpyPolicy
from logo_agent.tasks import load_task_config
import numpy as np
import pytest

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[3]
EXE = ROOT / 'install' / 'logo_agent' / 'lib' / 'logo_agent' / 'policy'
FORWARD, LEFT = 12, 14   # (0.22, 0) and (0.22, 1.5) in config/tasks/waypoint.yaml
LIMITS = (0.22 + 1e-6, 2.84 + 1e-6)


def fixed_policy(path, action, task='waypoint'):
    """Write a tiny policy that always picks ``action`` (its last bias dominates)."""
    cfg = load_task_config(task)
    dim = cfg.observation_dim
    rng = np.random.default_rng(0)
    bias = np.zeros(len(cfg.actions))
    bias[action] = 5.0
    layers = [(0.01 * rng.normal(size=(8, dim)), np.zeros(8)),
              (0.01 * rng.normal(size=(len(cfg.actions), 8)), bias)]
    meta = {'env_id': 'test', 'task': cfg.name, 'observation': {'dim': dim},
            'action': {'type': 'discrete', 'n': len(cfg.actions),
                       'table': cfg.action_table.tolist()},
            'network': {'hidden': [8], 'activation': 'tanh'}, 'task_frame': cfg.frame}
    NumpyPolicy(layers, 'tanh', np.zeros(dim), np.ones(dim), meta).save_npz(path)
    return str(path)


class ScriptedRobot:
    """Publishes odom (and scan) at 20 Hz from a mutable script; records cmd_vel and status."""

    def __init__(self, namespace):
        import rclpy
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import String
        self.rclpy, self.Odometry, self.LaserScan = rclpy, Odometry, LaserScan
        self.PoseStamped, self.String = PoseStamped, String
        self.ctx = rclpy.Context()
        rclpy.init(args=[], context=self.ctx)
        self.node = rclpy.create_node('scripted_robot', namespace=namespace, context=self.ctx)
        self.odom_pub = self.node.create_publisher(Odometry, 'odom', qos_profile_sensor_data)
        self.scan_pub = self.node.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)
        self.goal_pub = self.node.create_publisher(PoseStamped, 'goal_pose', 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.ckpt_pub = self.node.create_publisher(String, 'new_checkpoint', latched)
        self.lock = threading.Lock()
        self.cmds, self.status = [], []
        self.node.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, 10)
        self.node.create_subscription(String, 'policy/status', self._on_status, latched)
        # the script: what to publish each 50 ms
        self.odom_on, self.scan_on = True, True
        self.scan_ranges = [1.5] * 360
        self.scan_increment = None  # None: 2 pi / beams
        self.stamp_fn = lambda i: (i // 20, (i % 20) * 50_000_000)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.running = True
        self.threads = [threading.Thread(target=self._spin, daemon=True),
                        threading.Thread(target=self._publish, daemon=True)]
        for t in self.threads:
            t.start()

    def _spin(self):
        while self.running and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def _publish(self):
        i = 0
        while self.running and self.ctx.ok():
            sec, nsec = self.stamp_fn(i)
            if self.odom_on:
                msg = self.Odometry()
                msg.header.frame_id = 'odom'
                msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec), int(nsec)
                msg.pose.pose.orientation.z = math.sin(math.pi / 4)
                msg.pose.pose.orientation.w = math.cos(math.pi / 4)
                self.odom_pub.publish(msg)
            if self.scan_on:
                scan = self.LaserScan()
                scan.header.frame_id = 'base_scan'
                scan.header.stamp.sec, scan.header.stamp.nanosec = int(sec), int(nsec)
                scan.range_min, scan.range_max = 0.12, 3.5
                scan.ranges = [float(r) for r in self.scan_ranges]
                if self.scan_increment is not None:
                    scan.angle_increment = self.scan_increment
                elif self.scan_ranges:  # LDS-01 layout: beams over the full circle from 0
                    scan.angle_increment = 2 * math.pi / len(self.scan_ranges)
                self.scan_pub.publish(scan)
            i += 1
            time.sleep(0.05)

    def _on_cmd(self, msg):
        with self.lock:
            self.cmds.append((time.monotonic(), msg.twist.linear.x, msg.twist.angular.z))

    def _on_status(self, msg):
        with self.lock:
            self.status.append(json.loads(msg.data))

    def since(self, t0):
        with self.lock:
            return [c for c in self.cmds if c[0] >= t0]

    def last_status(self):
        with self.lock:
            return self.status[-1] if self.status else {}

    def publish_goal(self, x, y):
        msg = self.PoseStamped()
        msg.header.frame_id = 'odom'
        msg.pose.position.x, msg.pose.position.y = float(x), float(y)
        msg.pose.orientation.w = 1.0
        self.goal_pub.publish(msg)

    def close(self):
        self.running = False
        for t in self.threads:
            t.join(timeout=2)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


def _exe():
    """Return the installed executable (what ``ros2 run`` starts), else the module."""
    return [str(EXE)] if EXE.exists() else [sys.executable, '-m', 'logo_agent.nodes.policy_node']


def _start(namespace, log_path, *params):
    args = _exe() + ['--ros-args'] + [a for kv in ('use_sim_time:=false', *params)
                                      for a in ('-p', kv)] + ['-r', f'__ns:={namespace}']
    log = open(log_path, 'w')
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=dict(os.environ)), log


def _stop(proc, log):
    code = stop_processes([proc])[0]
    log.close()
    return code


def _wait(predicate, timeout, what, proc=None, log_path=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f'the policy node died while waiting for {what}:\n'
                                 + Path(log_path).read_text()[-3000:])
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f'timed out waiting for {what}')


def _settled(robot, seconds=0.6):
    """Commands of the last ``seconds`` after letting the node react for as long."""
    time.sleep(seconds)
    t0 = time.monotonic()
    time.sleep(seconds)
    return robot.since(t0)


def _stopped_once(cmds):
    """Whether ``cmds`` end in a stop: exactly one zero command, the last one (no stream)."""
    return bool(cmds) and cmds[-1][1:] == (0.0, 0.0) and sum(
        c[1:] == (0.0, 0.0) for c in cmds) == 1


def _stop_settles(robot, t_change, seconds=0.6):
    """Wait ``seconds`` twice; return (commands since ``t_change``, commands of the second)."""
    time.sleep(seconds)
    t0 = time.monotonic()
    time.sleep(seconds)
    return robot.since(t_change), robot.since(t0)


def _driving(cmds):
    return bool(cmds) and all(c[1] > 0.05 for c in cmds)


def _bounded(cmds):
    return all(math.isfinite(v) and math.isfinite(w) and abs(v) <= LIMITS[0]
               and abs(w) <= LIMITS[1] for _, v, w in cmds)


def test_obstacle_node_survives_bad_scans_stale_sensors_and_disordered_stamps(tmp_path):
    ns = '/hardscan'
    robot = ScriptedRobot(ns)
    log_path = tmp_path / 'policy.log'
    proc, log = _start(ns, log_path, 'task:=obstacle', 'waypoints:=[0.0, 1.0]',
                       'sensor_timeout:=0.5', 'control_rate:=10.0')
    alive = {'proc': proc, 'log_path': log_path}
    try:
        _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 30,
              'driving on a clean scan', **alive)
        cases = [
            ('too few beams', [1.5] * 10, None, 'scan invalid'),
            ('empty scan', [], None, 'scan invalid'),
            ('zero angle_increment', [1.5] * 360, 0.0, 'scan invalid'),
            ('a 90-degree field of view', [1.5] * 90, math.radians(1.0), 'scan invalid'),
        ]
        for what, ranges, increment, reason in cases:
            t_change = time.monotonic()
            robot.scan_ranges, robot.scan_increment = ranges, increment
            cmds, settled = _stop_settles(robot, t_change)
            assert proc.poll() is None, f'{what}: node died\n' + log_path.read_text()[-3000:]
            # One zero command, then silence while the scan stays unusable.
            assert _stopped_once(cmds) and not settled, (what, cmds[-5:], settled)
            assert robot.last_status().get('reason') == reason, (what, robot.last_status())
            robot.scan_ranges, robot.scan_increment = [1.5] * 360, None
            _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 5,
                  f'driving again after {what}', **alive)
        # Nothing within range is a reading, not a fault: NaN (LDS-02's empty bins), 0.0
        # (LDS-01's no return), a sector or the whole scan of them: keep driving.
        for ranges in ([math.nan] * 360, [1.5] * 30 + [math.nan] * 60 + [1.5] * 270,
                       [0.0] * 360):
            robot.scan_ranges = ranges
            cmds = _settled(robot)
            assert _driving(cmds) and robot.last_status().get('reason') == 'tracking'
        # inf is a valid "nothing within range" reading (REP-117): keep driving
        robot.scan_ranges = [math.inf] * 180 + [1.5] * 180
        cmds = _settled(robot)
        assert cmds and _bounded(cmds) and robot.last_status().get('reason') == 'tracking'
        # stale scan while odom keeps coming: stop within the timeout (+ watchdog period)
        robot.scan_ranges = [1.5] * 360
        robot.scan_on = False
        t_off = time.monotonic()
        # (the status follows the command: wait for both)
        _wait(lambda: _stopped_once(robot.since(t_off))
              and robot.last_status().get('reason') == 'scan stale', 3, 'stop on stale scan',
              **alive)
        assert time.monotonic() - t_off <= 0.5 + 0.8
        assert robot.last_status().get('reason') == 'scan stale'
        robot.scan_on = True
        _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 5, 'scan back', **alive)
        # stamps out of order (shuffled, in the far past and future): bounded commands, alive
        rng = np.random.default_rng(0)
        robot.stamp_fn = lambda i: (int(rng.integers(-2 ** 31, 2 ** 31 - 1)),
                                    int(rng.integers(0, 999_999_999)))
        cmds = _settled(robot, 1.0)
        assert proc.poll() is None and cmds and _bounded(cmds)
        # messages keep coming at 20 Hz but re-send one stamp (a frozen driver): stop
        t_frozen = time.monotonic()
        robot.stamp_fn = lambda i: (42, 0)
        _wait(lambda: _stopped_once(robot.since(t_frozen)) and robot.last_status().get(
            'reason') in ('odom stale', 'scan stale'), 3, 'stop on a frozen stamp', **alive)
        assert robot.last_status().get('reason') in ('odom stale', 'scan stale')
        robot.stamp_fn = lambda i: (100 + i // 20, (i % 20) * 50_000_000)
        _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 5, 'stamps advance again',
              **alive)
        # both sensors stop: the robot stops
        t_silent = time.monotonic()
        robot.odom_on = robot.scan_on = False
        _wait(lambda: _stopped_once(robot.since(t_silent)) and robot.last_status().get(
            'reason') in ('odom stale', 'scan stale'), 3, 'stop on silence', **alive)
        time.sleep(1.0)
        assert _stopped_once(robot.since(t_silent))  # one zero, not a stream
        assert robot.last_status().get('reason') in ('odom stale', 'scan stale')
    finally:
        code = _stop(proc, log)
        robot.close()
    assert code == 0, log_path.read_text()[-3000:]


class _WritesMarker:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, 'w'))


def test_waypoint_node_keeps_its_policy_through_bad_reloads_and_odd_goals(tmp_path):
    ns = '/hardreload'
    robot = ScriptedRobot(ns)
    robot.scan_on = False
    policy = tmp_path / 'p.npz'
    fixed_policy(policy, FORWARD)
    log_path = tmp_path / 'policy.log'
    proc, log = _start(ns, log_path, f'checkpoint:={policy}', 'checkpoint_topic:=new_checkpoint',
                       'waypoints:=[0.0, 100.0]', 'sensor_timeout:=0.5')
    alive = {'proc': proc, 'log_path': log_path}

    def forward():
        cmds = robot.since(time.monotonic() - 0.4)
        return bool(cmds) and all(c[1:] == (0.22, 0.0) for c in cmds)

    try:
        _wait(forward, 30, 'driving forward', **alive)
        marker = tmp_path / 'pwned'
        evil = tmp_path / 'evil.pt'
        evil.write_bytes(pickle.dumps({'policy': _WritesMarker(str(marker))}))
        other = fixed_policy(tmp_path / 'obstacle.npz', 3, task='obstacle')
        truncated = tmp_path / 'trunc.npz'
        truncated.write_bytes(policy.read_bytes()[:200])
        import torch
        structural = tmp_path / 'structural.pt'  # weights_only-loadable, wrong structure
        torch.save({'format_version': 1, 'policy': {}, 'meta': {
            'env_id': 'x', 'observation': 'x', 'action': {}, 'network': {}}}, structural)
        bad = [(other, 'observation dim'), (str(truncated), 'not a readable'),
               (str(structural), 'malformed'),
               (str(evil), 'not a readable'), (str(tmp_path / 'missing.npz'), 'no such'),
               ('/dev/null', '')]
        reloads = robot.last_status().get('reloads', 0)
        for path, needle in bad:
            robot.ckpt_pub.publish(robot.String(data=path))
            _wait(lambda: robot.last_status().get('error', '') not in ('',) and needle in
                  robot.last_status().get('error', ''), 10, f'refusal of {path}', **alive)
            _wait(forward, 3, f'still driving with the old policy after {path}', **alive)
            robot.ckpt_pub.publish(robot.String(data=''))  # clears nothing, must not crash
            time.sleep(0.2)
        assert not marker.exists()
        # the file the node loaded from is overwritten with garbage; a reload keeps the old
        policy.write_bytes(os.urandom(4096))
        client = robot.node.create_client(__import__('std_srvs.srv').srv.Trigger,
                                          f'{ns}/policy/reload')
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(__import__('std_srvs.srv').srv.Trigger.Request())
        _wait(future.done, 10, 'reload response', **alive)
        assert not future.result().success and future.result().message
        _wait(forward, 3, 'old policy kept after garbage on disk', **alive)
        assert robot.last_status().get('reloads', 0) == reloads
        # a good policy still loads afterwards
        fixed_policy(tmp_path / 'left.npz', LEFT)
        robot.ckpt_pub.publish(robot.String(data=str(tmp_path / 'left.npz')))
        _wait(lambda: all(c[2] == 1.5 for c in robot.since(time.monotonic() - 0.3))
              and robot.since(time.monotonic() - 0.3), 10, 'the good reload', **alive)
        # odd goals: far away (bounded commands), absurd (stop), NaN (ignored)
        robot.publish_goal(1e9, -1e9)
        cmds = _settled(robot)
        assert cmds and _bounded(cmds)
        assert robot.last_status().get('goal') == [1e9, -1e9]
        t_absurd = time.monotonic()
        robot.publish_goal(1e308, -1e308)
        cmds, settled = _stop_settles(robot, t_absurd)
        assert _stopped_once(cmds) and not settled, cmds[-3:]
        robot.publish_goal(math.nan, 0.0)
        _wait(lambda: 'not finite' in robot.last_status().get('error', ''), 5,
              'the refusal of a NaN goal', **alive)
        assert robot.last_status().get('goal') == [1e308, -1e308]
        assert proc.poll() is None
    finally:
        code = _stop(proc, log)
        robot.close()
    assert code == 0, log_path.read_text()[-3000:]


def test_unreachable_goal_stops_after_goal_timeout_in_process():
    from logo_agent.tasks.controller import ControllerConfig, PolicyController
    from logo_agent.tasks import load_task
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        policy = NumpyPolicy.load(fixed_policy(Path(tmp) / 'f.npz', FORWARD))
    ctl = PolicyController(load_task('waypoint'), ControllerConfig(goal_timeout=5.0), policy)
    ctl.set_goals([(0.0, 1e6)])
    for t in (0.0, 2.0, 5.0):
        ctl.on_odom((0.0, 0.0, math.pi / 2), t)
        assert ctl.decide(t).driving
    ctl.on_odom((0.0, 0.0, math.pi / 2), 5.1)
    assert ctl.decide(5.1).reason == 'goal timeout' and ctl.decide(5.1).command == (0.0, 0.0)
    ctl.set_goals([(0.0, 2e6)])  # a new goal restarts the clock
    assert ctl.decide(5.2).driving
    with pytest.raises(ValueError, match='goal_timeout'):
        ControllerConfig(goal_timeout=-1.0)


def test_policy_node_stops_on_an_unreachable_goal(tmp_path):
    ns = '/hardgoal'
    robot = ScriptedRobot(ns)
    robot.scan_on = False  # the robot never moves: every goal is unreachable
    log_path = tmp_path / 'policy.log'
    proc, log = _start(ns, log_path, f'checkpoint:={fixed_policy(tmp_path / "f.npz", FORWARD)}',
                       'waypoints:=[0.0, 100.0]', 'goal_timeout:=1.5')
    alive = {'proc': proc, 'log_path': log_path}
    try:
        _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 30, 'driving', **alive)
        t_drive = time.monotonic()
        _wait(lambda: _stopped_once(robot.since(t_drive))
              and robot.last_status().get('reason') == 'goal timeout', 5, 'goal timeout stop',
              **alive)
        assert time.monotonic() - t_drive <= 1.5 + 1.0
        assert robot.last_status().get('reason') == 'goal timeout'
        robot.publish_goal(0.0, 50.0)  # a new goal: drive again, then time out again
        _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 5, 'new goal', **alive)
        t_again = time.monotonic()
        _wait(lambda: _stopped_once(robot.since(t_again)), 5, 'second timeout', **alive)
    finally:
        code = _stop(proc, log)
        robot.close()
    assert code == 0, log_path.read_text()[-3000:]


def test_graph_check_waits_for_an_endpoints_node_name(monkeypatch):
    """DDS shows an endpoint before its node's name: the error names the node, once."""
    from types import MethodType, SimpleNamespace
    from logo_agent.nodes import policy_node

    def endpoint(name, gid, msgtype):
        return SimpleNamespace(node_name=name, node_namespace='_NODE_NAMESPACE_UNKNOWN_',
                               endpoint_gid=[gid] * 16, topic_type=msgtype, qos_profile=None)

    ours = endpoint('policy_node', 1, policy_node.TWIST_STAMPED_TYPE)
    ours.node_namespace = '/'
    bringup = endpoint('_NODE_NAME_UNKNOWN_', 2, policy_node.TWIST_TYPE)
    node = SimpleNamespace(stamped=True, cmd_pub=SimpleNamespace(topic_name='/cmd_vel'),
                           _inputs={}, _names=EndpointNames(),
                           get_publishers_info_by_topic=lambda topic: [ours],
                           get_subscriptions_info_by_topic=lambda topic: [bringup])
    node._is_self = lambda info: info is ours
    node._owner = MethodType(policy_node.PolicyNode._owner, node)
    clock = [50.0]
    monkeypatch.setattr(policy_node.time, 'monotonic', lambda: clock[0])
    assert policy_node.PolicyNode.graph_problems(node) == []
    clock[0] += 1.0
    bringup.node_name, bringup.node_namespace = 'turtlebot3_node', '/'
    problems = policy_node.PolicyNode.graph_problems(node)
    assert len(problems) == 1 and '/turtlebot3_node subscribes' in problems[0]
    bringup.node_name = '_NODE_NAME_UNKNOWN_'  # never named: reported after the grace period
    bringup.endpoint_gid = [3] * 16
    assert policy_node.PolicyNode.graph_problems(node) == []
    clock[0] += NAME_GRACE
    problems = policy_node.PolicyNode.graph_problems(node)
    assert len(problems) == 1 and 'node is unknown' in problems[0]


def test_integer_waypoints_drive_and_sighup_stops_the_robot(tmp_path):
    """Integer waypoints are numbers; a closed terminal (SIGHUP) stops the robot.

    `-p waypoints:=[0, 100]` is how people type them. SIGHUP must end in a zero command, as
    SIGINT and SIGTERM do.
    """
    import signal
    ns = '/hardhup'
    robot = ScriptedRobot(ns)
    log_path = tmp_path / 'policy.log'
    proc, log = _start(ns, log_path, f'checkpoint:={fixed_policy(tmp_path / "f.npz", FORWARD)}',
                       'waypoints:=[0, 100]')
    alive = {'proc': proc, 'log_path': log_path}
    try:
        _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 30, 'driving', **alive)
        t_hup = time.monotonic()
        proc.send_signal(signal.SIGHUP)
        code = proc.wait(timeout=10)
        time.sleep(0.3)
        after = robot.since(t_hup)
    finally:
        stop_processes([proc])
        log.close()
        robot.close()
    assert code == 0, log_path.read_text()[-3000:]
    assert after and after[-1][1:] == (0.0, 0.0), after


@pytest.mark.parametrize('param, message', [
    ('waypoints:=[a, b]', 'parameter waypoints: expected a list of numbers'),
    ('control_rate:=fast', 'parameter control_rate: expected a number'),
    ('cmd_vel_stamped:=1', 'parameter cmd_vel_stamped: expected true or false'),
])
def test_a_parameter_of_the_wrong_type_is_one_line(tmp_path, param, message):
    out = subprocess.run(_exe() + ['--ros-args', '-p', param, '-r', '__ns:=/hardparam'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'policy: {message}'), out.stderr
    assert 'Traceback' not in out.stderr + out.stdout


def test_a_remap_that_rewrites_the_robots_topic_too_is_one_line(tmp_path):
    # -r cmd_vel:=cmd_vel_policy also rewrites robot_cmd_vel_topic 'cmd_vel': the final zero
    # would never reach the robot, so the node refuses to start and names the parameters.
    out = subprocess.run(_exe() + ['--ros-args', '-r', 'cmd_vel:=cmd_vel_policy', '-p',
                                   'robot_cmd_vel_topic:=cmd_vel', '-r', '__ns:=/hardremap'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('policy: parameters cmd_vel_topic'), lines
    assert '/hardremap/cmd_vel_policy' in lines[0] and '-p cmd_vel_topic:=' in lines[0]
    # The same with distinct parameters that a remap folds into one topic.
    out = subprocess.run(_exe() + ['--ros-args', '-p', 'cmd_vel_topic:=cmd_vel_policy', '-p',
                                   'robot_cmd_vel_topic:=cmd_vel', '-r', 'cmd_vel:=cmd_vel_policy',
                                   '-r', '__ns:=/hardremap'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'a remap sends the commands' in out.stderr, out.stderr


def test_a_params_file_rcl_cannot_parse_is_one_line(tmp_path):
    params = tmp_path / 'mixed.yaml'
    params.write_text('policy:\n  ros__parameters:\n    waypoints: [1.0, 2]\n')
    out = subprocess.run(_exe() + ['--ros-args', '--params-file', str(params)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('policy: ') and 'line_num 3' in lines[0]
    assert '[1.0, 2.0]' in lines[0] and '.c:' not in lines[0], lines


def test_blocked_straight_ahead_sends_one_zero_not_a_stream(tmp_path):
    """A robot that holds its last command, an obstacle ahead, a policy that wants straight on.

    The node must stop the robot with one zero and then stay silent (a teleop can take over),
    and drive again once the way is clear.
    """
    ns = '/hardblock'
    robot = ScriptedRobot(ns)
    log_path = tmp_path / 'policy.log'
    proc, log = _start(ns, log_path, f'checkpoint:={fixed_policy(tmp_path / "f.npz", FORWARD)}',
                       'waypoints:=[0.0, 100.0]')
    alive = {'proc': proc, 'log_path': log_path}
    try:
        _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 30, 'driving', **alive)
        t_block = time.monotonic()
        robot.scan_ranges = [0.15 if (i < 10 or i > 350) else 1.5 for i in range(360)]
        since, last = _stop_settles(robot, t_block)
        assert _stopped_once(since), since[-5:]
        assert last == [], f'a stream while blocked: {last[:5]}'
        assert robot.last_status().get('reason') == 'obstacle ahead'
        robot.scan_ranges = [1.5] * 360
        _wait(lambda: _driving(robot.since(time.monotonic() - 0.3)), 5, 'driving again', **alive)
    finally:
        code = _stop(proc, log)
        robot.close()
    assert code == 0, log_path.read_text()[-3000:]
